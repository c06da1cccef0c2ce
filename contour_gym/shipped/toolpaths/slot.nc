%
(a keyhole slot: a 30 mm slot of width 10 mm with half-circle ends, then a cw circle at its end)
G21 G90 G17
G0 X0 Y0
G1 X30 F1500
G3 X30 Y10 R5
G1 X0
G3 X0 Y0 R5
G0 X45 Y5
G2 X45 Y5 I-5 J0 F900
M30
%
