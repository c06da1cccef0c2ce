%
(rounded rectangle 40 x 25 mm, corner radius 5 mm, clockwise: G2 arcs by I J and by R)
G21 G90 G17
G0 X0 Y5
G1 Y20 F1500
G2 X5 Y25 I5 J0
G1 X35
G2 X40 Y20 I0 J-5
G1 Y5
G2 X35 Y0 R5
G1 X5
G2 X0 Y5 R5
M30
%
