%
(two slots in one program at 3.6 m/min under M3: each pass starts in the air at Z0.5, ramps in over 6 mm,)
(cuts a slot with a half-circle end, ramps out and leaves in the air; a G0 between the slots ends the first pass)
N10 G21 G90 G17 G94
N20 G0 X-8 Y0 Z2
N30 M3 S18000
N40 G1 X-8 Y0 Z0.5 F1200
N50 G1 X0 Y0 F3600
N60 X6 Z-0.8
N70 X30
N80 G2 X30 Y-8 R4
N90 G1 X10
N100 X6 Y-6 Z0.5
N110 X-4 Y-6
N120 G0 Z3
N130 G0 X-8 Y-20
N140 G1 Z0.5 F1200
N150 G1 X0 Y-20 F3600
N160 X6 Y-18 Z-0.8
N170 X26 Y-12
N180 G3 X34 Y-16 R4.5
N190 G1 X42 Y-26
N200 X46 Y-28 Z0.5
N210 X56 Y-30
N220 G0 Z5
N230 M5
N240 M30
%
