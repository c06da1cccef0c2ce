"""G-code interpreter: hand-worked programs (mm, s, rad). Expected values are computed by
hand in the comments, never by calling the code under test."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from contour_gym.contours.gcode import Arc, Line, Pass, cutting_moves, move_passes, read_program

approx = pytest.approx
PI = math.pi


def ends(moves) -> list[tuple]:
    return [(m.start, m.end) for m in moves]


# ---------------------------------------------------------------------------------------
# Straight moves: absolute, incremental, mm, inch, feed
# ---------------------------------------------------------------------------------------
def test_absolute_mm_square():
    moves = cutting_moves("G21 G90 G17\nG0 X0 Y0\nG1 X10 Y0 F600\nX10 Y10\nX0\nY0\n")
    # A 10 mm square from the origin, counter-clockwise; F600 mm/min = 10 mm/s.
    assert moves == [
        Line((0.0, 0.0), (10.0, 0.0), 10.0, 3),
        Line((10.0, 0.0), (10.0, 10.0), 10.0, 4),
        Line((10.0, 10.0), (0.0, 10.0), 10.0, 5),
        Line((0.0, 10.0), (0.0, 0.0), 10.0, 6),
    ]


def test_incremental_square_from_offset_start():
    # Rapid to (5, 5) absolute, then G91 steps +10 X, +10 Y, -10 X, -10 Y.
    moves = cutting_moves("G0 X5 Y5\nG91 G1 X10 F600\nY10\nX-10\nY-10\n")
    assert ends(moves) == [((5.0, 5.0), (15.0, 5.0)), ((15.0, 5.0), (15.0, 15.0)),
                           ((15.0, 15.0), (5.0, 15.0)), ((5.0, 15.0), (5.0, 5.0))]
    # Back to G90: X0 is absolute again, from (5, 5) to (0, 5).
    back = cutting_moves("G0 X5 Y5\nG91 G1 X10 F600\nG90 X0\n")
    assert back[-1].start == (15.0, 5.0) and back[-1].end == (0.0, 5.0)


def test_inch_absolute_and_incremental():
    # G20: X1 Y1 = (25.4, 25.4) mm; X2 = 50.8 mm. F10 in/min = 25.4 * 10 / 60 = 4.2333 mm/s.
    moves = cutting_moves("G20 G90\nG0 X1 Y1\nG1 X2 F10\nG91 X0.5 Y-0.25\n")
    assert moves[0].start == approx((25.4, 25.4)) and moves[0].end == approx((50.8, 25.4))
    assert moves[0].feed == approx(25.4 * 10 / 60)
    # +0.5 in = +12.7 mm, -0.25 in = -6.35 mm from (50.8, 25.4) -> (63.5, 19.05).
    assert moves[1].end == approx((63.5, 19.05))


def test_feed_conversion_and_modal_feed():
    moves = cutting_moves("G1 X1 F600\nX2\nX3 F120\nG0 X0\nG1 X1\n")
    # F600 mm/min = 10 mm/s; modal on the next line; F120 = 2 mm/s, kept across a G0.
    assert [m.feed for m in moves] == approx([10.0, 10.0, 2.0, 2.0])


def test_feed_keeps_its_speed_when_units_change():
    # Decision: F is stored as mm/s when read; G20 later does not rescale it.
    moves = cutting_moves("G21 G1 X1 F600\nG20 X1\n")
    assert moves[1].feed == approx(10.0) and moves[1].end == approx((25.4, 0.0))


def test_units_on_a_line_apply_to_its_f():
    # G20 and F10 on one line: F10 is in in/min -> 4.2333 mm/s.
    assert cutting_moves("G20 G1 X1 F10\n")[0].feed == approx(25.4 * 10 / 60)


def test_program_starts_at_origin():
    # No G0 first: the first G1 starts at (0, 0).
    assert cutting_moves("G1 X3 Y4 F60\n") == [Line((0.0, 0.0), (3.0, 4.0), 1.0, 1)]


# ---------------------------------------------------------------------------------------
# Arcs
# ---------------------------------------------------------------------------------------
def test_arc_ij_ccw_quarter():
    # From (10, 0), G3 to (0, 10) with I-10 J0: centre (0, 0), radius 10,
    # counter-clockwise from 0 rad to pi/2: sweep +pi/2.
    (arc,) = cutting_moves("G0 X10 Y0\nG3 X0 Y10 I-10 J0 F600\n")
    assert isinstance(arc, Arc) and arc.ccw
    assert arc.centre == approx((0.0, 0.0)) and arc.radius == approx(10.0)
    assert arc.sweep == approx(PI / 2) and arc.end == (0.0, 10.0) and arc.line == 2


def test_arc_ij_cw_quarter_and_long_way():
    # From (0, 10), G2 to (10, 0), J-10: centre (0, 0); clockwise pi/2 -> 0: sweep -pi/2.
    (arc,) = cutting_moves("G0 X0 Y10\nG2 X10 Y0 J-10 F600\n")  # a missing I is 0
    assert not arc.ccw and arc.centre == approx((0.0, 0.0)) and arc.sweep == approx(-PI / 2)
    # From (10, 0), G2 to (0, 10) around (0, 0): clockwise 0 -> -pi/2 -> -pi -> pi/2,
    # three quarters: sweep -3*pi/2.
    (arc,) = cutting_moves("G0 X10\nG2 X0 Y10 I-10 F600\n")
    assert arc.centre == approx((0.0, 0.0)) and arc.sweep == approx(-3 * PI / 2)


def test_arc_ij_incremental_centre_relative_to_start():
    # G91: end = (10, 0) + (-10, +10) = (0, 10); centre = start + (I, J) = (0, 0).
    (arc,) = cutting_moves("G0 X10 Y0\nG91 G3 X-10 Y10 I-10 J0 F600\n")
    assert arc.end == approx((0.0, 10.0)) and arc.centre == approx((0.0, 0.0))
    # G90 too: I J stay relative to the start (G91.1 convention), not absolute.
    (arc,) = cutting_moves("G0 X20 Y5\nG90 G3 X10 Y15 I-10 J0 F600\n")
    assert arc.centre == approx((10.0, 5.0)) and arc.sweep == approx(PI / 2)


def test_full_circles_by_ij():
    # From (5, 0), I-5: centre (0, 0), radius 5, start == end. G2: sweep -2*pi; G3: +2*pi.
    (cw,) = cutting_moves("G0 X5 Y0\nG2 I-5 J0 F600\n")
    assert cw.start == cw.end == (5.0, 0.0)
    assert cw.centre == approx((0.0, 0.0)) and cw.radius == approx(5.0)
    assert cw.sweep == approx(-2 * PI)
    (ccw,) = cutting_moves("G0 X5 Y0\nG3 X5 Y0 I-5 F600\n")
    assert ccw.sweep == approx(2 * PI)
    # Incremental with a zero step is also a full circle.
    (inc,) = cutting_moves("G0 X5 Y0\nG91 G3 X0 Y0 I-5 F600\n")
    assert inc.sweep == approx(2 * PI) and inc.start == inc.end


def test_full_circle_survives_float_drift():
    # 0.1 + 0.2 != 0.3 in binary; the end X0.3 must still close the circle.
    (_, _, arc) = cutting_moves("G91 G1 X0.1 F600\nX0.2\nG90 G2 X0.3 Y0 I1\n")
    assert arc.start == arc.end and arc.sweep == approx(-2 * PI)


def test_arc_ij_end_off_circle_within_tolerance():
    # From (10, 0), centre (0, 0): the end (0, 10.0005) is 5e-4 mm off radius 10,
    # inside 1e-3 + 1e-6 * 10 mm: accepted, end kept as programmed.
    (arc,) = cutting_moves("G0 X10\nG3 X0 Y10.0005 I-10 F600\n")
    assert arc.end == (0.0, 10.0005) and arc.radius == approx(10.0)


def test_arcs_by_r_both_signs():
    # Start (10, 0), end (0, 10): chord 10*sqrt(2), half-chord 5*sqrt(2), so for |R| = 10
    # the centre is sqrt(100 - 50) = 7.07 mm off the chord midpoint (5, 5): at (0, 0) or
    # (10, 10).
    prog = "G0 X10 Y0\n{} X0 Y10 R{} F600\n"
    # G3 R+10: shorter ccw arc, centre (0, 0), 0 -> pi/2: sweep +pi/2.
    (a,) = cutting_moves(prog.format("G3", "10"))
    assert a.centre == approx((0.0, 0.0)) and a.sweep == approx(PI / 2)
    # G3 R-10: longer ccw arc, centre (10, 10); start is at -pi/2, end at pi from it:
    # ccw -pi/2 -> pi is 3*pi/2.
    (a,) = cutting_moves(prog.format("G3", "-10"))
    assert a.centre == approx((10.0, 10.0)) and a.sweep == approx(3 * PI / 2)
    # G2 R+10: shorter cw arc, centre (10, 10): cw -pi/2 -> -pi: sweep -pi/2.
    (a,) = cutting_moves(prog.format("G2", "10"))
    assert a.centre == approx((10.0, 10.0)) and a.sweep == approx(-PI / 2)
    # G2 R-10: longer cw arc, centre (0, 0): cw 0 -> pi/2 the long way: sweep -3*pi/2.
    (a,) = cutting_moves(prog.format("G2", "-10"))
    assert a.centre == approx((0.0, 0.0)) and a.sweep == approx(-3 * PI / 2)
    assert a.radius == approx(10.0)


def test_half_circle_by_r_and_rounding_tolerance():
    # (0, 0) -> (10, 0), R5: the centre is the midpoint (5, 0), cw over the top: sweep -pi.
    (a,) = cutting_moves("G2 X10 Y0 R5 F600\n")
    assert a.centre == approx((5.0, 0.0)) and a.sweep == approx(-PI)
    # Chord 10.001: R5 is 5e-4 mm short of the half-chord 5.0005, within 1e-3 + 5e-6:
    # taken as a half circle about the midpoint (5.0005, 0).
    (a,) = cutting_moves("G2 X10.001 Y0 R5 F600\n")
    assert a.centre == approx((5.0005, 0.0)) and abs(a.sweep) == approx(PI)


def test_modal_arc_and_inch_arc():
    # G20: from (1, 0) in = (25.4, 0) mm, G3 to (0, 1) in with I-1: centre (0, 0), r 25.4 mm.
    # The next line repeats G3 (modal) from (0, 25.4) to (-25.4, 0) with J-1: centre (0, 0).
    a, b = cutting_moves("G20\nG0 X1 Y0\nG3 X0 Y1 I-1 F10\nX-1 Y0 J-1\n")
    assert a.radius == approx(25.4) and a.centre == approx((0.0, 0.0))
    assert b.ccw and b.centre == approx((0.0, 0.0)) and b.sweep == approx(PI / 2)
    assert b.feed == approx(25.4 * 10 / 60)


def test_helical_z_is_ignored():
    (arc,) = cutting_moves("G0 X5\nG2 I-5 Z-1 F600\n")
    assert arc.start == arc.end == (5.0, 0.0) and arc.sweep == approx(-2 * PI)


# ---------------------------------------------------------------------------------------
# Syntax: comments, N, blank lines, %, modal forms
# ---------------------------------------------------------------------------------------
def test_comments_line_numbers_blank_lines_and_percent():
    prog = "\n".join([
        "%",                                # 1
        "(program header; with a semicolon)",  # 2
        "N10 G21 G90 G17 G40 G54 G80 G94 G91.1 ; safe start",  # 3
        "",                                 # 4
        "N20 T1 M6 (tool change)",          # 5
        "N30 S12000 M3 M8",                 # 6
        "N40 G00 X0 Y0",                    # 7
        "   ",                              # 8
        "N50 G01 X5 (feed) F300 ; 5 mm/s",  # 9
        "N60 Y5",                           # 10: modal G1 and modal F
        "n70 g03 x0 y5 i-2.5 j0",           # 11: lower case; centre (2.5, 5)
        "N80 G1 Y0",                        # 12
        "N90 G43 Z20 H1 M5 M9",             # 13: a Z-only move in G1: no Line
        "N100 G49 M30",                     # 14
        "%",                                # 15
    ])
    moves = cutting_moves(prog)
    assert [m.line for m in moves] == [9, 10, 11, 12]  # source lines, not N numbers
    assert ends(moves) == [((0.0, 0.0), (5.0, 0.0)), ((5.0, 0.0), (5.0, 5.0)),
                           ((5.0, 5.0), (0.0, 5.0)), ((0.0, 5.0), (0.0, 0.0))]
    assert all(m.feed == approx(5.0) for m in moves)
    assert moves[2].centre == approx((2.5, 5.0)) and moves[2].sweep == approx(PI)


def test_motion_word_alone_sets_the_mode():
    # "G1" alone moves nothing and needs no F; the next bare coordinate is a G1.
    moves = cutting_moves("G1\nF60\nX1\n")
    assert moves == [Line((0.0, 0.0), (1.0, 0.0), 1.0, 3)]


def test_words_without_spaces_and_signs():
    moves = cutting_moves("G1X+1.5Y-.5F600\n")
    assert moves[0].end == (1.5, -0.5)


def test_lines_after_program_end_are_not_read():
    # Decision: M30 ends the program (as on a controller); what follows is not interpreted.
    assert len(cutting_moves("G1 X1 F600 M30\nG41\nG1 X9\n")) == 1


def test_crlf_line_endings():
    moves = cutting_moves("G0 X0\r\nG1 X1 F600\r\n\r\nX2\r\n")
    assert [m.line for m in moves] == [2, 4]


def test_repeated_point_gives_no_line():
    assert cutting_moves("G1 X1 F600\nX1\nY0\n") == [Line((0.0, 0.0), (1.0, 0.0), 10.0, 1)]


# ---------------------------------------------------------------------------------------
# Passes
# ---------------------------------------------------------------------------------------
PASSES = """G21 G90
G0 X0 Y0 Z5
G1 Z-1 F600
G1 X10
Y10
G0 Z5
G0 Z-1
G1 X0
G0 Z5
G0 X20 Y0
G1 Z-1
G1 X30
G0 X40 (rapid)
G0 X0 Y0
M30
"""


def test_passes_split_by_rapids_and_z_moves():
    # Lines 3 and 11 plunge (Z only): no move, and (since issue 23) a pass break, as XY stops
    # for them. Lines 6-7 rapid in Z only: they end the pass too (before issue 23 lines 4-8
    # were one pass). Line 10 rapids in XY: a new pass. Lines 13-14 rapid with nothing cut
    # between: no empty pass. Every cut is at Z-1; no M3, so nothing counts as cutting.
    def cut(a, b, line):
        return Line(a, b, 10.0, line, z_start=-1.0, z_end=-1.0)
    passes = move_passes(PASSES)
    assert passes == [
        Pass((cut((0.0, 0.0), (10.0, 0.0), 4), cut((10.0, 0.0), (10.0, 10.0), 5)), 4, 5),
        Pass((cut((10.0, 10.0), (0.0, 10.0), 8),), 8, 8),
        Pass((cut((20.0, 0.0), (30.0, 0.0), 12),), 12, 12),
    ]
    assert [m.line for m in cutting_moves(PASSES)] == [4, 5, 8, 12]


def test_pass_moves_are_contiguous_with_arcs():
    prog = "G0 X10 Y0\nG3 X0 Y10 R10 F600\nG1 X-10\nG0 X50\nG2 I-5\n"
    p1, p2 = move_passes(prog)
    assert [type(m) for m in p1.moves] == [Arc, Line] and (p1.first_line, p1.last_line) == (2, 3)
    assert p1.moves[0].end == p1.moves[1].start == (0.0, 10.0)
    assert p2.moves[0].start == (50.0, 10.0) and p2.moves[0].centre == approx((45.0, 10.0))


def test_program_with_no_cutting_gives_no_passes():
    assert move_passes("%\nG0 X5 Y5\nG1 Z-1 F100\nG0 Z5\n%\n") == []


# ---------------------------------------------------------------------------------------
# Errors: each names its line and word
# ---------------------------------------------------------------------------------------
ERRORS = [
    ("G18 G2 X0 Z5 I-5", r"line 2: G2 in the G18 \(XZ\) plane is not supported: only G17 \(XY\) arcs"),
    ("G19 G3 X1 I1", r"line 2: G3 in the G19 \(YZ\) plane"),
    ("G81 X0 Y0 Z-1 R1", r"line 2: G81 \(canned cycle\)"),
    ("G73 Z-1 Q1", r"line 2: G73 \(canned cycle\)"),
    ("G74", r"line 2: G74 \(canned cycle\)"),
    ("G76", r"line 2: G76 \(canned cycle\)"),
    ("G89 Z-1", r"line 2: G89 \(canned cycle\)"),
    ("G41 D1", r"line 2: G41 \(cutter compensation"),
    ("G42 D1", r"line 2: G42 \(cutter compensation"),
    ("G90.1", r"line 2: G90.1 \(absolute arc centres\)"),
    ("G93", r"line 2: G93 \(inverse-time feed\)"),
    ("G4", r"line 2: G4 needs P, the dwell in seconds"),
    ("G92 X0", r"line 2: G92 \(coordinate system offset\) is not supported"),
    ("G1.5", r"line 2: G1.5 is not a supported G code"),
    ("M62 P1", r"line 2: M62 is not a supported M code"),
    ("M98 P100", r"line 2: M98 \(subroutine call\) is not supported"),
    ("G1 X1 A5", r"line 2: word A5 is not supported"),
    ("H1", r"line 2: H1 is only accepted with G43"),
    ("G1 X1.2.3", r"line 2: X1\.2\.3: malformed number '1\.2\.3' after X"),
    ("G1 X--5", r"line 2: X--5: malformed number '--5' after X"),
    ("G1 X Y1", r"line 2: X has no number after it"),  # spaces go first: XY1
    ("G1 Z", r"line 2: Z has no number after it"),
    ("G1.55", r"line 2: G1\.55: malformed number '1\.55' after G"),
    ("M3.5", r"line 2: M3\.5: malformed number '3\.5' after M"),
    ("G1 X1 F0", r"line 2: F0: F must be > 0"),
    ("G1 X1 F-5", r"line 2: F-5: F must be > 0"),
    ("G0 G1 X5", r"line 2: two motion words G0 and G1 on one line"),
    ("G2 G3 X5 I1", r"line 2: two motion words G2 and G3"),
    ("G20 G21", r"line 2: two units words G20 and G21"),
    ("G2 X10 Y0 R5 I5", r"line 2: G2 with both R and I/J"),
    ("G2", r"line 2: G2 with no X/Y/I/J/R"),
    ("G3 Z-1", r"line 2: G3 with no X/Y/I/J/R"),
    ("G3 X10 Y0", r"line 2: G3 needs I/J or R"),
    ("G1 X1 X2", r"line 2: X2 given twice on one line"),
    ("G1 N10 X1", r"line 2: N10: N must be the first word"),
    ("T1.5", r"line 2: T1.5: T must be an unsigned integer"),
    ("G1 X5 I2", r"line 2: I2 is only valid with G2/G3, not G1"),
    ("G1 X5 (oops", r"line 2: comment '\(' is not closed"),
    ("G1 X5 (a (b) c)", r"line 2: nested '\('"),
    ("G1 X5 )", r"line 2: '\)' without '\('"),
    ("/G1 X5", r"line 2: unexpected '/'"),
    ("%G1", r"line 2: unexpected '%'"),
    # Arc geometry (start (10, 0) from line 1):
    ("G2 X0 Y10 I-9", r"line 2: G2: arc end is not on the circle"),   # 9 vs sqrt(101) mm
    # 0.011 mm off radius 10: within LinuxCNC's 0.0283 mm, over its 0.1 % (0.01 mm)
    ("G3 X0 Y10.011 I-10", r"line 2: G3: arc end is not on the circle"),
    ("G2 I0 J0 X10", r"line 2: G2: arc radius is zero"),
    ("G2 X10 Y0 R5", r"line 2: R5: a full circle cannot be given by R"),
    ("G2 X20.1 Y0 R5", r"line 2: R5: radius 5 mm is smaller than half the chord"),
    ("G2 X0 R0", r"line 2: R0: arc radius is zero"),
]


@pytest.mark.parametrize("line2, message", ERRORS, ids=[e[0] for e in ERRORS])
def test_unsupported_forms_name_line_and_word(line2: str, message: str):
    with pytest.raises(ValueError, match=message):
        cutting_moves(f"G0 X10 Y0 F600\n{line2}\n")


def test_cutting_without_feed():
    with pytest.raises(ValueError, match=r"line 3: G1 with no feed rate"):
        cutting_moves("G0 X1\nG1\nG1 X2\n")  # "G1" alone (line 2) moves nothing: no error
    with pytest.raises(ValueError, match=r"line 1: G2 with no feed rate"):
        cutting_moves("G2 X10 R5\n")
    with pytest.raises(ValueError, match=r"line 1: G1 with no feed rate"):
        cutting_moves("G1 Z-1\n")  # a plunge is a cutting move too


def test_coordinates_before_any_motion_mode():
    with pytest.raises(ValueError, match=r"line 1: X5 with no motion mode"):
        cutting_moves("X5 Y5\n")


def test_error_line_counts_blank_and_comment_lines():
    prog = "%\n(header)\n\nG21\n; note\nG0 X0\nG41 (not here)\n"
    with pytest.raises(ValueError, match=r"^line 7: G41 \(cutter compensation, left\) is not supported"):
        cutting_moves(prog)


# ---------------------------------------------------------------------------------------
# Source: path or text
# ---------------------------------------------------------------------------------------
def test_path_and_text_give_identical_results(tmp_path: Path):
    f = tmp_path / "part.nc"
    f.write_text(PASSES, encoding="utf-8")
    for source in (f, str(f), PASSES, PASSES.encode("utf-8")):
        assert read_program(source) == PASSES
        assert move_passes(source) == move_passes(PASSES)
        assert cutting_moves(source) == cutting_moves(PASSES)


def test_one_line_text_that_names_no_file_is_text():
    assert cutting_moves("G1 X1 F600") == [Line((0.0, 0.0), (1.0, 0.0), 10.0, 1)]


def test_bom_and_non_utf8(tmp_path: Path):
    f = tmp_path / "bom.nc"
    f.write_bytes(b"\xef\xbb\xbfG1 X1 F600\n")
    assert cutting_moves(f) == [Line((0.0, 0.0), (1.0, 0.0), 10.0, 1)]
    with pytest.raises(ValueError, match="not valid UTF-8"):
        cutting_moves(b"G1 X1 F600 (\xff)\n")
    bad = tmp_path / "latin1.nc"
    bad.write_bytes(b"(caf\xe9)\nG1 X1 F600\n")
    with pytest.raises(ValueError, match="not valid UTF-8"):
        read_program(bad)
