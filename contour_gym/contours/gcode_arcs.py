"""Arc centres of G2/G3 moves (mm) and the tolerance on their end points, by LinuxCNC's rule
(src/emc/rs274ngc/interp_arc.cc, arc_data_ijk / arc_data_r, constants of interp_internal.hh):

* I J arcs: with r1 the distance centre-start and r2 centre-end, the arc is refused when
  r1 or r2 is below RADIUS_TOLERANCE (zero radius), or when |r1 - r2| exceeds the absolute
  CENTER_ARC_RADIUS_TOLERANCE (2 * sqrt 2 * 0.001 in = 0.0718 mm under G20, 2 * sqrt 2 * 0.01 mm
  = 0.0283 mm under G21: an end and centre rounded to 0.001 in or 0.01 mm), or the relative
  |r1 - r2| / max(r1, r2) exceeds SPIRAL_RELATIVE_TOLERANCE = 0.001. Both must hold.
  On top of LinuxCNC's window this reader keeps its older one, |r1 - r2| <= 1e-3 mm + 1e-6 r1,
  so that no arc it accepted before is refused (LinuxCNC's relative 0.1 % alone would refuse a
  0.8 um rounding of a 0.5 mm radius).
* R arcs: the half chord may exceed |R| by RADIUS_TOLERANCE (0.00005 in = 0.00127 mm, the same
  length in both units), or by the older 1e-3 mm + 1e-6 |R| where that is larger; within it
  the arc is a half circle about the chord's midpoint.

The end point is kept as programmed; an end within 1e-6 mm of the start closes a full circle.
"""
from __future__ import annotations

import math

from .gcode_words import Word, fail

__all__ = ["arc_by_ij", "arc_by_r", "Point"]

Point = tuple[float, float]

MM_PER_INCH = 25.4
RADIUS_TOLERANCE_INCH = 0.00005                        # in (interp_internal.hh)
RADIUS_TOLERANCE_MM = RADIUS_TOLERANCE_INCH * MM_PER_INCH  # mm: 0.00127, in either unit
CENTER_ARC_RADIUS_TOLERANCE_INCH = 2 * 0.001 * math.sqrt(2.0)  # in
CENTER_ARC_RADIUS_TOLERANCE_MM = 2 * 0.01 * math.sqrt(2.0)     # mm
SPIRAL_RELATIVE_TOLERANCE = 0.001                      # |r1 - r2| / max(r1, r2)
OLD_TOL_MM = 1e-3    # mm: the reader's older absolute window, kept (it is pieces.JOIN_TOLERANCE)
OLD_TOL_REL = 1e-6   # its relative part (x radius)
FULL_CIRCLE_SNAP_MM = 1e-6  # an arc end this close to its start closes a full circle


def spiral_tolerance_mm(inch: bool) -> float:
    """LinuxCNC's absolute bound on |r1 - r2| of an I J arc, mm, in the program's units."""
    return CENTER_ARC_RADIUS_TOLERANCE_INCH * MM_PER_INCH if inch else CENTER_ARC_RADIUS_TOLERANCE_MM


def arc_by_ij(start: Point, end: Point, i: float, j: float, inch: bool, motion: str,
              line: int) -> tuple[Point, Point]:
    """(centre, end) of an I J arc (I J in mm, relative to the start, G91.1)."""
    centre = (start[0] + i, start[1] + j)
    r1, r2 = math.dist(centre, start), math.dist(centre, end)
    if r1 < RADIUS_TOLERANCE_MM:
        raise fail(line, f"{motion}: arc radius is zero (centre to start {r1:.6g} mm, below LinuxCNC's "
                         f"{RADIUS_TOLERANCE_MM:g} mm; check I/J)")
    err = abs(r1 - r2)
    linuxcnc_ok = err <= spiral_tolerance_mm(inch) and err / max(r1, r2) <= SPIRAL_RELATIVE_TOLERANCE
    if not (linuxcnc_ok or err <= OLD_TOL_MM + OLD_TOL_REL * r1):
        raise fail(line, f"{motion}: arc end is not on the circle: centre to start {r1:.6g} mm, to end "
                         f"{r2:.6g} mm, {err:.3g} mm apart; LinuxCNC allows {spiral_tolerance_mm(inch):.4g} mm "
                         f"({'G20' if inch else 'G21'}) and {SPIRAL_RELATIVE_TOLERANCE:.1%} of the radius "
                         "(check I/J and X/Y)")
    if math.dist(start, end) <= FULL_CIRCLE_SNAP_MM:
        end = start  # rounding must not turn a full circle into a zero-length arc
    return centre, end


def arc_by_r(start: Point, end: Point, r_word: Word, radius: float, ccw: bool, line: int) -> Point:
    """Centre of an R arc (radius in mm, signed): R > 0 the shorter arc, R < 0 the longer."""
    chord = math.dist(start, end)
    if radius == 0.0:
        raise fail(line, f"{r_word.text}: arc radius is zero")
    if chord == 0.0:
        raise fail(line, f"{r_word.text}: a full circle cannot be given by R; use I/J")
    half = chord / 2.0
    allowed = max(RADIUS_TOLERANCE_MM, OLD_TOL_MM + OLD_TOL_REL * abs(radius))
    if half - abs(radius) > allowed:
        raise fail(line, f"{r_word.text}: radius {abs(radius):.6g} mm is smaller than half the chord "
                         f"({half:.6g} mm) by more than {allowed:.3g} mm")
    h = math.sqrt(max(radius * radius - half * half, 0.0))  # centre's distance off the chord
    ux, uy = (end[0] - start[0]) / chord, (end[1] - start[1]) / chord
    # The shorter CCW arc has its centre left of start->end; CW or R < 0 flips the side.
    side = (1.0 if ccw else -1.0) * (1.0 if radius > 0 else -1.0)
    mx, my = (start[0] + end[0]) / 2.0, (start[1] + end[1]) / 2.0
    return (mx - side * h * uy, my + side * h * ux)
