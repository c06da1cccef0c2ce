%
(rounded rectangle 40 x 25 mm, corner radius 5 mm, counter-clockwise: G3 arcs by I J and by R)
G21 G90 G17
G0 X5 Y0
G1 X35 F1500
G3 X40 Y5 I0 J5
G1 Y20
G3 X35 Y25 I-5 J0
G1 X5
G3 X0 Y20 R5
G1 Y5
G3 X5 Y0 R5
M30
%
