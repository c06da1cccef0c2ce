"""The G-code reader against LinuxCNC's own interpreter on the real programs of the corpus.

``rs274`` (LinuxCNC's standalone interpreter, Debian package ``linuxcnc-uspace``) prints the
canonical machining commands a program makes. For every corpus program that LinuxCNC runs and
our reader is meant to accept, the cutting moves (STRAIGHT_FEED / ARC_FEED; rapids excluded)
must agree with ``gcode.cutting_moves(path=...)`` in order: start and end points and arc
centres within 2 um per coordinate, and each arc's direction. rs274 prints 4 decimals in the
program's units (mm, or inch after G20: 0.00005 in = 1.27 um of rounding), hence 2 um.
Moves that change no XY position (plunges, retracts) make no move in our reader and are
dropped from rs274's list; full circles are kept.

Skipped, saying why, where ``rs274`` is not installed (``apt-get install linuxcnc-uspace``).
"""
from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from contour_gym.contours.gcode import Arc, cutting_moves

CORPUS = Path(__file__).parent / "data" / "gcode_corpus"
ENTRIES = json.loads((CORPUS / "MANIFEST.json").read_text())["entries"]
TOLERANCE_MM = 2e-3   # per coordinate: rs274's 4 decimals in inch are 1.27 um
STILL_MM = 1e-3       # a move that shifts XY by no more than this is a plunge or retract
MM_PER_INCH = 25.4
_CALL = re.compile(r"^\s*\d+\s+N\S*\s+([A-Z_0-9]+)\((.*)\)\s*$")


def run_rs274(program: Path, workdir: Path) -> dict:
    """Run ``rs274 -g`` on ``program`` in ``workdir`` (with a tool table of tools 0..99, so a
    T word never fails) and return its canonical calls, the exit code and the last message."""
    tools = workdir / "tools.tbl"
    tools.write_text("".join(f"T{i} P{i} Z0 D0.125 ;\n" for i in range(100)))
    done = subprocess.run(["rs274", "-t", str(tools), "-g", str(program)], cwd=workdir, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=120)
    calls = []
    for line in done.stdout.splitlines():
        m = _CALL.match(line)
        if m:
            calls.append((m.group(1), m.group(2)))
    # its complaints (and the line they concern) go to stderr
    messages = [line.strip() for line in done.stderr.splitlines() if line.strip() and line.strip() != "executing"]
    return {"calls": calls, "returncode": done.returncode, "messages": messages}


def canonical_cuts(calls: list) -> list:
    """The XY cutting moves of rs274's canonical calls, in mm: dicts with ``start``, ``end``
    and, for arcs, ``centre`` and ``ccw``. ARC_FEED's arguments (LinuxCNC canon.hh) are
    first_end, second_end, first_axis, second_axis, rotation (+ counter-clockwise), axis_end..."""
    scale, plane = 1.0, "CANON_PLANE_XY"
    pos = [0.0, 0.0, 0.0]
    cuts = []
    for name, args in calls:
        vals = [a.strip() for a in args.split(",")] if args else []
        if name == "USE_LENGTH_UNITS":
            scale = MM_PER_INCH if "INCHES" in args else 1.0
        elif name == "SELECT_PLANE":
            plane = args.strip()
        elif name in ("SET_G5X_OFFSET", "SET_G92_OFFSET"):
            offsets = [float(v) for v in vals[1:] if v] if name == "SET_G5X_OFFSET" else [float(v) for v in vals]
            assert all(v == 0.0 for v in offsets), f"{name}({args}): our reader applies no offsets"
        elif name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED"):
            new = [float(v) * scale for v in vals[:3]]
            if name == "STRAIGHT_FEED" and math.dist(pos[:2], new[:2]) > STILL_MM:
                cuts.append({"start": tuple(pos[:2]), "end": tuple(new[:2])})
            pos = new
        elif name == "ARC_FEED":
            first, second, c1, c2 = (float(v) * scale for v in vals[:4])
            rotation, axis_end = int(vals[4]), float(vals[5]) * scale
            if plane != "CANON_PLANE_XY":
                new = [second, pos[1], first] if plane == "CANON_PLANE_XZ" else [pos[0], first, second]
                cuts.append({"start": tuple(pos[:2]), "end": tuple(new[:2]), "plane": plane})
                pos = new
                continue
            cuts.append({"start": tuple(pos[:2]), "end": (first, second), "centre": (c1, c2), "ccw": rotation > 0})
            pos = [first, second, axis_end]
    return cuts


def _ours(path: Path, still_mm: float = STILL_MM) -> list:
    out = []
    for m in cutting_moves(path=path):
        if isinstance(m, Arc):
            out.append({"start": m.start, "end": m.end, "centre": m.centre, "ccw": m.ccw, "line": m.line})
        elif m.length > still_mm:
            out.append({"start": m.start, "end": m.end, "line": m.line})
    return out


def _close(a, b) -> bool:
    return all(abs(p - q) <= TOLERANCE_MM for p, q in zip(a, b))


def _params():
    for e in ENTRIES:
        if e["expect"] != "accept":
            continue
        marks = [pytest.mark.xfail(strict=True, reason=f"pending the new reader: today {e['today']!r}")] \
            if e.get("pending_reader") else []
        yield pytest.param(e, id=e["file"], marks=marks)


@pytest.mark.skipif(shutil.which("rs274") is None,
                    reason="no rs274 (LinuxCNC's standalone interpreter): apt-get install linuxcnc-uspace")
@pytest.mark.parametrize("entry", list(_params()))
def test_cutting_moves_match_linuxcnc(entry, tmp_path):
    path = CORPUS / entry["file"]
    run = run_rs274(path, tmp_path)
    # rs274 exits 1 for a program without M2/M30 or with a closing '%' it did not open, after
    # every move ran; any other complaint means LinuxCNC did not run the whole program
    ends = " ".join(run["messages"])
    assert run["returncode"] == 0 or "program end" in ends or "Bad character '%'" in ends, ends
    theirs = canonical_cuts(run["calls"])
    ours = _ours(path)
    if len(ours) != len(theirs):
        # a program of moves below rs274's printed resolution (4 decimals: 2.54 um in inch) keeps
        # or drops them differently there: then every end point of either side (all of ours, the
        # shortest moves too) must lie within that resolution and the tolerance of one of the other
        _same_points_within_resolution(_ours(path, still_mm=0.0), theirs)
        return
    for i, (a, b) in enumerate(zip(ours, theirs)):
        where = f"move {i} (source line {a['line']}): ours {a}, rs274 {b}"
        assert ("centre" in a) == ("centre" in b), where
        assert _close(a["start"], b["start"]) and _close(a["end"], b["end"]), where
        if "centre" in a:
            assert _close(a["centre"], b["centre"]) and a["ccw"] == b["ccw"], where


RESOLUTION_MM = 1e-4 * MM_PER_INCH  # rs274 prints 4 decimals of the program's unit


def _same_points_within_resolution(ours: list, theirs: list) -> None:
    import numpy as np

    a = np.array([m["end"] for m in ours])
    b = np.array([m["end"] for m in theirs])
    for p, q, who in ((a, b, "ours"), (b, a, "rs274's")):
        near = np.array([np.hypot(*(q - x).T).min() for x in p])
        assert near.max() <= RESOLUTION_MM + TOLERANCE_MM, f"{who} end point {p[near.argmax()]} far from the other's"


def test_canonical_cuts_reads_a_known_listing():
    """The rs274 listing parser on a hand-made listing: a traverse, a plunge (dropped), a line,
    a clockwise arc and, in inch, a counter-clockwise one; values worked out by hand."""
    listing = [("USE_LENGTH_UNITS", "CANON_UNITS_MM"), ("SELECT_PLANE", "CANON_PLANE_XY"),
               ("STRAIGHT_TRAVERSE", "1.0000, 2.0000, 5.0000, 0, 0, 0"),
               ("STRAIGHT_FEED", "1.0000, 2.0000, -1.0000, 0, 0, 0"),
               ("STRAIGHT_FEED", "11.0000, 2.0000, -1.0000, 0, 0, 0"),
               ("ARC_FEED", "21.0000, 2.0000, 16.0000, 2.0000, -1, -1.0000, 0, 0, 0"),
               ("USE_LENGTH_UNITS", "CANON_UNITS_INCHES"),
               ("ARC_FEED", "1.0000, 0.0000, 0.5000, 0.0000, 1, 0.0000, 0, 0, 0")]
    cuts = canonical_cuts(listing)
    assert cuts[0] == {"start": (1.0, 2.0), "end": (11.0, 2.0)}
    assert cuts[1] == {"start": (11.0, 2.0), "end": (21.0, 2.0), "centre": (16.0, 2.0), "ccw": False}
    assert cuts[2] == {"start": (21.0, 2.0), "end": (25.4, 0.0), "centre": (12.7, 0.0), "ccw": True}
    assert len(cuts) == 3
