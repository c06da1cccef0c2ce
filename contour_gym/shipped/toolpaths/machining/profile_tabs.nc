%
(profile with tabs: a 60 x 40 mm outside profile cut 1 mm deep in one pass under M3 at 3 m/min;)
(the tool starts in the air, ramps in, and lifts over a tab on each side: ramp up to 0.5 mm above)
(the stock top over 3 mm, 8 mm in the air, ramp back in over 3 mm; a move with an end below Z0 cuts)
N10 G21 G90 G17 G94
N20 G0 X-10 Y0 Z2
N30 M3 S18000
N40 G1 X-10 Y0 Z0.5 F1200
N50 G1 X-2 Y0 F3000
N60 X4 Z-1
N70 X23
N80 X26 Z0.5
N90 X34
N100 X37 Z-1
N110 X60
N120 Y13
N130 Y16 Z0.5
N140 Y24
N150 Y27 Z-1
N160 Y40
N170 X37
N180 X34 Z0.5
N190 X26
N200 X23 Z-1
N210 X0
N220 Y27
N230 Y24 Z0.5
N240 Y16
N250 Y13 Z-1
N260 Y0
N270 X4 Z0.5
N280 X12
N290 G0 Z5
N300 M5
N310 M30
%
