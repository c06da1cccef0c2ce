%
(pocket with ramped entries: two rounded rings of a 40 x 26 mm pocket, 1 mm deep, under M3 at 3 m/min;)
(each ring starts in the air at Z0.5, ramps in over 6 mm, cuts its ring, ramps out; an air move between)
N10 G21 G90 G17 G94
N20 G0 X4 Y6 Z2
N30 M3 S18000
N40 G1 X4 Y6 Z0.5 F1200
N50 G1 X12 Y6 F3000
N60 X18 Z-1
N70 X33
N80 G3 X36 Y9 R3
N90 G1 Y17
N100 G3 X33 Y20 R3
N110 G1 X9
N120 G3 X6 Y17 R3
N130 G1 Y9
N140 G3 X9 Y6 R3
N150 G1 X18
(ramp out, 10 mm in the air to the outer ring, ramp in)
N160 X22 Y4 Z0.5
N170 X30 Y1
N180 X36 Y0 Z-1
N190 X37
N200 G3 X40 Y3 R3
N210 G1 Y23
N220 G3 X37 Y26 R3
N230 G1 X3
N240 G3 X0 Y23 R3
N250 G1 Y3
N260 G3 X3 Y0 R3
N270 G1 X36
N280 X42 Z0.5
N290 X50
N300 G0 Z5
N310 M5
N320 M30
%
