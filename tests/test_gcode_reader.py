"""The G-code reader on what real CAM programs and controllers write (issue 23): one small
synthetic program per feature, each checked against values worked by hand in the comments
(mm, s), following LinuxCNC's rules as gcode.py's docstring lists them."""
from __future__ import annotations

import math

import pytest

from contour_gym.contours import Toolpath
from contour_gym.contours.gcode import (Arc, Line, cutting_moves, move_passes, program_notes, read_passes)
from contour_gym.contours.programs import from_gcode, gcode_passes, gcode_passes_and_notes

approx = pytest.approx


def one_error(program: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        cutting_moves(text=program)


# ----------------------------------------------------------------------------- 1. whitespace
def test_spaces_inside_words_are_removed_as_on_linuxcnc():
    # "G 1" is G1, "X 1 0.5" is X10.5, "Y -2" is Y-2, "F 6 00" is F600 (10 mm/s).
    (move,) = cutting_moves(text="G 1 X 1 0.5 Y -2 F 6 00\n")
    assert move.end == (10.5, -2.0) and move.feed == approx(10.0)
    # "Z -1.5": the plunge then the cut at Z-1.5 (the message was "malformed number in Z").
    (cut,) = cutting_moves(text="G1 Z -1.5 F100\nG1 X5\n")
    assert cut.z_start == cut.z_end == -1.5
    # "X1 0" is X10, as LinuxCNC reads it
    assert cutting_moves(text="G1 X1 0 F600\n")[0].end == (10.0, 0.0)
    # a tab counts as a space; a comment in the middle still separates nothing
    assert cutting_moves(text="G1\tX2 (two) Y3 F600\n")[0].end == (2.0, 3.0)


# ----------------------------------------------------------------------------- 2. G4 dwell
def test_g4_dwell_stops_the_move_before_it_and_adds_up():
    prog = "\n".join([
        "G1 X10 F600",      # 1: dwells 0.5 + 0.25 = 0.75 s at its end
        "G4 P0.5",          # 2
        "G4 P0.25",         # 3
        "G1 Y10",           # 4: G4 P0 is an exact stop: 0.0
        "G4 P0",            # 5
        "X0",               # 6: no stop
        "G4 P1 G1 Y0",      # 7: the dwell runs before the line's motion: on line 6's move
    ])
    passes = move_passes(text=prog)
    assert len(passes) == 1  # a dwell does not end the pass
    assert [m.stop_after for m in passes[0].moves] == [0.75, 0.0, 1.0, None]


def test_g4_errors_and_the_dwell_at_rest():
    one_error("G1 X1 F600\nG4\n", r"^line 2: G4 needs P, the dwell in seconds")
    one_error("G1 X1 F600\nG4 P-1\n", r"^line 2: G4 P-1: a dwell must be in \[0, 3600\] s")
    one_error("G1 X1 F600\nG4 P3000\nG4 P700\n", r"^line 3: G4 P700: the dwells after line 1 add up to 3700 s")
    one_error("G1 X1 F600 P2\n", r"^line 1: P2 is only accepted with G4 \(dwell\) or G64 \(blend tolerance\)")
    one_error("G4 P1 G64 P0.1\n", r"^line 1: P1 is ambiguous with both G4 and G64")
    # after a rapid the feed is at rest: nothing to record, a note says so
    moves = cutting_moves(text="G0 X5\nG4 P2\nG1 X6 F600\n")
    assert moves[0].stop_after is None
    assert program_notes(text="G0 X5\nG4 P2\nG1 X6 F600\n") == [
        "G4 dwell with no cutting move before it in its pass ignored: 1 time, first at line 2; the feed is at rest "
        "there (after a rapid, a Z move or before the first move)",
        "no spindle-on (M3/M4): no move counts as cutting"]


# ----------------------------------------------------------------------------- 3. path control
def test_g61_and_g64_p_set_how_each_move_ends():
    prog = "\n".join([
        "G61.1",             # 1
        "G1 X10 F600",       # 2: exact stop
        "Y10",               # 3: exact stop
        "G64 P0.02",         # 4
        "X0",                # 5: blends within 0.02 mm
        "G64",               # 6
        "Y0",                # 7: the default
        "G20 G64 P0.001",    # 8: 0.001 in = 0.0254 mm (units on the line apply to P)
        "X1",                # 9
        "G64 P0",            # 10
        "Y1",                # 11: sharp corner
        "G61 G21",           # 12
        "X0",                # 13: exact path: no blend (tolerance 0), no stop between co-linear moves
    ])
    moves = cutting_moves(text=prog)
    assert [m.stop_after for m in moves] == [0.0, 0.0, None, None, None, None, None]
    assert [m.tolerance for m in moves] == [None, None, 0.02, None, approx(0.0254), 0.0, 0.0]
    # G61 as LinuxCNC's exact path: co-linear moves run through, a corner stops
    path = from_gcode(text="G61\nG1 X10 F600\nX20\nY10\n")
    assert [j.kind for j in path.joins] == ["smooth", "sharp"] and [j.stops for j in path.joins] == [False, True]


def test_g64_q_is_noted_and_p_is_bounded():
    notes = program_notes(text="G64 P0.01 Q0.005\nG1 X1 F600\n")
    assert notes[0] == "Q of G64 (naive-CAM tolerance) ignored: 1 time, first at line 1"
    one_error("G64 P20\n", r"^line 1: G64 P20: the blend tolerance 20 mm must be in \[0, 10\] mm")
    one_error("G20 G64 P0.5\n", r"^line 1: G64 P0.5: the blend tolerance 12.7 mm")  # 0.5 in
    one_error("G1 X1 F600 Q1\n", r"^line 1: Q1 is only accepted with G64")


# ----------------------------------------------------------------------------- 4. arc tolerance
ARC_CASES = [
    # (program after the start point, accepted?) with the start at (X, 0) given per case.
    # r = 50 mm, end 0.025 mm off: under LinuxCNC's 0.0283 mm (G21) and 0.05 % < 0.1 %: taken
    ("G0 X50\nG3 X0 Y50.025 I-50 F600", True),
    # r = 50, 0.03 mm off: over 0.0283 mm, though only 0.06 % of the radius: refused
    ("G0 X50\nG3 X0 Y50.03 I-50 F600", False),
    # r = 10, 0.009 mm off: 0.0899 % of 10.009 mm: taken; 0.011 mm: 0.1099 %: refused
    ("G0 X10\nG3 X0 Y10.009 I-10 F600", True),
    ("G0 X10\nG3 X0 Y10.011 I-10 F600", False),
    # r = 0.5, 0.0008 mm off: 0.16 %, over LinuxCNC's 0.1 %, but within the reader's older
    # 1e-3 + 5e-7 mm: still taken (nothing accepted before is refused)
    ("G0 X10\nG3 X9.5 Y0.5008 I-0.5 F600", True),
    # G20, r = 5 in: 0.0025 in (0.0635 mm) off is under 2 sqrt2 0.001 in = 0.00283 in and
    # 0.05 %: taken; the same 0.0635 mm in G21 (r = 127 mm) is over 0.0283 mm: refused
    ("G20\nG0 X5\nG3 X0 Y5.0025 I-5 F10", True),
    ("G20\nG0 X5\nG3 X0 Y5.003 I-5 F10", False),     # 0.003 in > 0.00283 in
    ("G0 X127\nG3 X0 Y127.0635 I-127 F600", False),
    # R arcs, chord 10 mm: R4.9988 is 0.0012 mm short of the half chord, within LinuxCNC's
    # 0.00005 in = 0.00127 mm: a half circle; R4.9987 is 0.0013 mm short: refused
    ("G0 X0\nG2 X10 Y0 R4.9988 F600", True),
    ("G0 X0\nG2 X10 Y0 R4.9987 F600", False),
    # G20, chord 1 in: R0.49996 is 0.00004 in (0.001016 mm) short: taken; R0.49994 (0.00006 in)
    ("G20\nG0 X0\nG2 X1 Y0 R0.49996 F10", True),
    ("G20\nG0 X0\nG2 X1 Y0 R0.49994 F10", False),
]


@pytest.mark.parametrize("program, accepted", ARC_CASES, ids=[c[0].split("\n")[-1] for c in ARC_CASES])
def test_arc_end_tolerance_is_linuxcncs(program: str, accepted: bool):
    if accepted:
        (arc,) = cutting_moves(text=program)
        assert isinstance(arc, Arc)
    else:
        with pytest.raises(ValueError, match=r"^line \d: (G3: arc end is not on the circle|R.*is smaller than half)"):
            cutting_moves(text=program)


def test_arc_end_kept_as_programmed_and_zero_radius():
    (arc,) = cutting_moves(text="G0 X50\nG3 X0 Y50.025 I-50 F600\n")
    assert arc.end == (0.0, 50.025) and arc.centre == (0.0, 0.0) and arc.radius == 50.0
    # R4.9988 over a 10 mm chord: a half circle about the midpoint (5, 0)
    (half,) = cutting_moves(text="G2 X10 Y0 R4.9988 F600\n")
    assert half.centre == approx((5.0, 0.0)) and abs(half.sweep) == approx(math.pi)
    # a radius of 0.001 mm is under LinuxCNC's 0.00127 mm: zero
    one_error("G0 X10\nG2 X10 I0.001 F600\n", r"^line 2: G2: arc radius is zero")


def test_arcs_linuxcnc_accepts_are_toolpaths_with_exact_joins():
    # 0.025 mm off radius 50: more than pieces.JOIN_TOLERANCE (1e-3 + 5e-5 mm), so the
    # programmed centre (0, 0) moves to the nearest point equidistant from the start (50, 0)
    # and the end (0, 50.025): (x-50)^2 + y^2 = x^2 + (y-50.025)^2 is the line a.p = b with
    # a = (-100, 100.05), b = 50.025^2 - 50^2 = 2.500625, whose point nearest the origin is
    # b a / |a|^2 = (-0.0124969, 0.0125031).
    prog = "M3\nG0 X50 Y0 Z1\nG1 Z-1 F600\nG3 X0 Y50.025 I-50\nG1 X-10\n"
    (path,), notes = gcode_passes_and_notes(text=prog)
    a, b = (-100.0, 100.05), 50.025 ** 2 - 50.0 ** 2
    k = b / (a[0] ** 2 + a[1] ** 2)
    assert list(dict(path.pieces[0])["centre"]) == approx([k * a[0], k * a[1]], abs=1e-12)
    assert list(dict(path.pieces[0])["end"]) == approx([0.0, 50.025], abs=1e-12)
    assert list(dict(path.pieces[1])["start"]) == approx([0.0, 50.025], abs=1e-12)   # the join: to rounding
    assert notes[-1].startswith("arc ends more than 0.001 mm off their circle (within LinuxCNC's tolerance) "
                                "re-centred on the chord's bisector, both ends on the circle: 1 time, first at line 4")
    # within JOIN_TOLERANCE the programmed centre is kept (as before issue 23)
    (kept,) = gcode_passes(text="G0 X10\nG3 X0 Y10.0005 I-10 F600\n")
    assert list(dict(kept.pieces[0])["centre"]) == [0.0, 0.0]


# ----------------------------------------------------------------------------- 5. K
def test_k_on_g17_arcs_is_ignored_elsewhere_refused():
    with_k = cutting_moves(text="G0 X10\nG3 X0 Y10 I-10 J0 K0 F600\n")
    assert with_k == cutting_moves(text="G0 X10\nG3 X0 Y10 I-10 J0 F600\n")
    assert program_notes(text="G0 X10\nG3 X0 Y10 I-10 K0 F600\nX-10 Y0 J-10 K2.5\n")[0] == (
        "K on a G17 arc ignored: 2 times, first at line 2; K is the centre's Z offset, nothing in XY")
    one_error("G1 X5 K1 F600\n", r"^line 1: K1 is only valid with G2/G3, not G1")


# ----------------------------------------------------------------------------- 6. M words, offsets, G53
CAM_PREAMBLE = "\n".join([
    "G90 G94 G17 G21",        # 1
    "G54",                    # 2
    "T1 M6",                  # 3
    "S12000 M3",              # 4
    "M8",                     # 5
    "G53 G0 Z0",              # 6: a retract in machine coordinates
    "G0 X0 Y0",               # 7
    "M7 M8",                  # 8
    "G1 X10 F600",            # 9
    "M67 E0 Q50",             # 10
    "M8",                     # 11
    "G55",                    # 12
    "M9 M5",                  # 13
    "M30",                    # 14
])


def test_ignored_words_are_noted_once_per_kind():
    assert program_notes(text=CAM_PREAMBLE) == [
        "G54 (work offset) ignored: 1 time, first at line 2; no work offset is applied (all offsets zero): the "
        "program's coordinates are used as they stand",
        "T (tool select) ignored: 1 time, first at line 3",
        "M6 (tool change) ignored: 1 time, first at line 3",
        "S (spindle speed) ignored: 1 time, first at line 4",
        "M8 (flood coolant) ignored: 3 times, first at line 5",
        "G53 (machine coordinates) Z move taken in program coordinates: 1 time, first at line 6; the machine's "
        "offsets are not known",
        "M7 (mist coolant) ignored: 1 time, first at line 8",
        "M67 (analog output, synchronised: laser power) with its E and Q ignored: 1 time, first at line 10",
        "G55 (work offset) ignored: 1 time, first at line 12; no work offset is applied (all offsets zero): the "
        "program's coordinates are used as they stand",
        "M9 (coolant off) ignored: 1 time, first at line 13",
        # the cut at line 9 is at Z0, the stock top: not below it
        "the spindle is on (M3/M4) but no move goes below the stock top (z < 0 mm): no move counts as cutting",
    ]
    (move,) = cutting_moves(text=CAM_PREAMBLE)
    assert move == Line((0.0, 0.0), (10.0, 0.0), 10.0, 9)


def test_refused_machine_words():
    one_error("G53 G0 X0 Y0\n", r"^line 1: G53 X0: a move in machine coordinates cannot be placed without the "
                                r"machine's offsets; only a Z-only G53 move")
    one_error("G91 G53 G0 Z0\n", r"^line 1: G53 in G91")
    one_error("G53 G2 Z0 I1\n", r"^line 1: G53 needs G0 or G1")
    one_error("M67 E0\n", r"^line 1: M67 needs E \(the output number\) and Q \(the value\)")
    one_error("E1\n", r"^line 1: E1 is only accepted with M67 \(analog output\) or M68")
    one_error("M3 M5\n", r"^line 1: two spindle words M3 and M5 on one line")


FUSION_END = "\n".join([
    "G90 G94 G17 G21",        # 1
    "G28 G91 Z0",             # 2: Z home (unknown): Z = +inf
    "G90",                    # 3
    "G0 X1 Y1",               # 4: XY known
    "M3 S1000",               # 5
    "G1 Z-1 F100",            # 6: from +inf down: a Z move
    "G1 X5",                  # 7: (1, 1) -> (5, 1) at Z-1, cutting
    "G28 G91 X0 Y0",          # 8: X Y home (unknown)
    "G90",                    # 9
    "G0 Z5",                  # 10
    "M30",                    # 11
])


def test_g28_returns_home_to_an_unknown_position():
    (move,) = cutting_moves(text=FUSION_END)
    assert (move.start, move.end, move.line, move.z_start, move.cutting) == ((1.0, 1.0), (5.0, 1.0), 7, -1.0, True)
    assert program_notes(text=FUSION_END)[0] == (
        "G28 (return to a stored position) taken as a rapid to an unknown position: 2 times, first at line 2; X/Y "
        "are unknown until an absolute G0/G1 X Y gives them, Z is above the stock")
    # a G1 with Z above the stock after G28 Z: z_start is +inf
    (high,) = cutting_moves(text="M3\nG28 G91 Z0\nG90 G1 X1 F600\n")
    assert high.z_start == math.inf and not high.cutting
    one_error("G1 X1 F100\nG30 G91 X0\nG90 G1 X5\n", r"^line 3: G1 from or to an unknown X/Y \(the G28/G30 at line 2")
    one_error("G28\nG0 X1\nG1 X2 F100\n", r"^line 3: G1 from or to an unknown X/Y")  # Y still unknown
    one_error("G28 G1 X1\n", r"^line 1: G28 and G1 on one line")


# ----------------------------------------------------------------------------- 7. planes
def test_g18_g19_take_lines_and_refuse_arcs():
    prog = "G18\nG1 X10 Z-1 F600\nG19\nG0 Y5\nG1 Y10 Z-2\nG17\nG2 X10 Y0 I0 J-5\n"
    moves = cutting_moves(text=prog)
    # (0,0) -> (10,0) at Z 0 -> -1; rapid to (10, 5); (10, 5) -> (10, 10); arc about (10, 5)
    assert [(m.start, m.end) for m in moves] == [((0.0, 0.0), (10.0, 0.0)), ((10.0, 5.0), (10.0, 10.0)),
                                                 ((10.0, 10.0), (10.0, 0.0))]
    assert moves[2].centre == approx((10.0, 5.0))
    one_error("G18\nG2 X10 Z0 I5 F600\n", r"^line 2: G2 in the G18 \(XZ\) plane is not supported")
    one_error("G19 G3 Y1 J1 F600\n", r"^line 1: G3 in the G19 \(YZ\) plane")


# ----------------------------------------------------------------------------- 8. O-words, #
@pytest.mark.parametrize("line, message", [
    ("O100 sub", r"^line 1: O-word subroutines are not supported"),
    ("o<name> call [1]", r"^line 1: O-word subroutines are not supported"),
    ("o100 endsub", r"^line 1: O-word subroutines are not supported"),
    ("#1 = 5", r"^line 1: # parameters are not supported"),
    ("G1 X#1 S#<speed>", r"^line 1: # parameters are not supported"),
    ("G1 X[1+2] F600", r"^line 1: expressions in \[ \] are not supported"),
])
def test_programming_words_are_refused_by_name(line: str, message: str):
    one_error(line + "\n", message)


# ----------------------------------------------------------------------------- 9. Z and engagement
ENGAGE = "\n".join([
    "G21 G90 M3 S10000",   # 1
    "G0 X0 Y0 Z5",         # 2
    "G1 Z-1 F300",         # 3: plunge: a pass break
    "G1 X10 F600",         # 4: cuts at Z-1
    "G1 X20 Z-2",          # 5: a ramp stays in the pass
    "G0 Z5",               # 6: retract: break
    "G0 X30",              # 7
    "G1 X40 Z-1",          # 8: from Z5 down to Z-1: crosses the stock top: cuts
    "G1 X50 Z5",           # 9: back up: crosses it: cuts
    "G1 X60",              # 10: at Z5: above the stock: not cutting
    "M5",                  # 11
    "G1 Z-1",              # 12: break
    "G1 X70",              # 13: spindle off: not cutting
])


def test_z_moves_end_passes_and_cutting_needs_spindle_and_depth():
    passes = move_passes(text=ENGAGE)
    assert [[m.line for m in p.moves] for p in passes] == [[4, 5], [8, 9, 10], [13]]
    moves = [m for p in passes for m in p.moves]
    assert [(m.z_start, m.z_end) for m in moves] == [(-1, -1), (-1, -2), (5, -1), (-1, 5), (5, 5), (-1, -1)]
    assert [m.cutting for m in moves] == [True, True, True, True, False, False]
    # with the stock top at Z10, the move at Z5 (line 10) is in the material too
    assert [m.cutting for m in cutting_moves(text=ENGAGE, stock_top_z=10.0)] == [True] * 5 + [False]


def test_helix_stays_a_cutting_arc_and_a_laser_cuts_nothing():
    (helix,) = cutting_moves(text="M4\nG0 X5\nG1 Z-0.5 F100\nG2 I-5 Z-1.5 F600\n")
    assert (helix.z_start, helix.z_end, helix.cutting) == (-0.5, -1.5, True) and helix.sweep == approx(-2 * math.pi)
    laser = "G0 X0 Y0\nG1 X10 F600 S500\nY10\n"
    assert not any(m.cutting for m in cutting_moves(text=laser))
    assert program_notes(text=laser)[-1] == "no spindle-on (M3/M4): no move counts as cutting"


@pytest.mark.parametrize("bad", [math.nan, math.inf, 1000.5, -2000.0, True, "0"])
def test_stock_top_z_is_validated(bad):
    with pytest.raises(ValueError, match=r"stock_top_z = .* must be a finite number in \[-1000, 1000\] mm"):
        move_passes(text="G1 X1 F600\n", stock_top_z=bad)
    with pytest.raises(ValueError, match=r"stock_top_z"):
        gcode_passes(text="G1 X1 F600\n", stock_top_z=bad)


# ----------------------------------------------------------------------------- 10-11. notes and pieces
def test_read_passes_gives_passes_and_notes_in_one_read():
    passes, notes = read_passes(ENGAGE)
    assert passes == move_passes(text=ENGAGE) and notes == program_notes(text=ENGAGE)
    assert notes == ["S (spindle speed) ignored: 1 time, first at line 1"]


def test_pieces_carry_stop_tolerance_and_cutting_into_toolpaths():
    prog = "M3\nG1 Z-1 F600\nG61.1\nG1 X10\nG4 P2\nG64 P0.05\nY10\nG64\nX0\n"
    (path,), notes = gcode_passes_and_notes(text=prog)
    assert isinstance(path, Toolpath)
    specs = [dict(p) for p in path.pieces]
    assert [s.get("stop_after") for s in specs] == [2.0, None, None]      # exact stop + 2 s dwell
    assert [s.get("tolerance") for s in specs] == [None, 0.05, None]
    assert [s["cutting"] for s in specs] == [True, True, True]
    assert path.engaged_intervals() == [(0.0, 30.0)]                       # 10 + 10 + 10 mm
    assert from_gcode(text=prog).describe() == path.describe()
    assert "stop_after" not in specs[1] and "tolerance" not in specs[0]   # omitted when None
