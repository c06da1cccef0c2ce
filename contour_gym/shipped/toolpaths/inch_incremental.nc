%
(hexagon in inches with incremental moves: side 0.8 in = 20.32 mm, F30 in/min = 12.7 mm/s)
G20 G90 G17
G0 X0 Y0
G91
G1 X0.8 Y0 F30
X0.4 Y0.69282
X-0.4 Y0.69282
X-0.8 Y0
X-0.4 Y-0.69282
X0.4 Y-0.69282
G90
M30
%
