%
(pocket outline: a 40 x 25 mm rectangle, sharp corners, climb direction)
N10 G21 G90 G17 G94
N20 G0 X0 Y0
N30 G1 X40 F1200
N40 Y25
N50 X0
N60 Y0
N70 M30
%
