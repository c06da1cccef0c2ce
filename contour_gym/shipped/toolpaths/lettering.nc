%
(lettering "CG", 20 mm tall: two passes, a rapid between the letters)
G21 G90 G17
(C: an arc of radius 10 mm about X10 Y10 from the upper right, counter-clockwise)
G0 X17.0711 Y17.0711
G3 X17.0711 Y2.9289 I-7.0711 J-7.0711 F1200
(G: the same arc, then a bar in toward the centre and a short stroke down)
G0 X42.0711 Y17.0711
G3 X45 Y10 I-7.0711 J-7.0711
G1 X36
G1 Y7
M30
%
