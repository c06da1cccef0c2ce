"""Real G-code programs from public repositories (tests/data/gcode_corpus, README.md there)
read by ``programs.gcode_passes(path=...)``, each against its manifest entry's ``expect``:

* ``"accept"``: no exception, at least one pass, every number of the geometry finite, every
  pass longer than 0 mm, and every XY end point of every move inside the entry's
  ``xy_range_mm`` (the box of the cutting moves' end points that LinuxCNC's rs274 printed for
  the file, rounded out to 0.01 mm with at least 5 um to spare for its 4-decimal print and an
  arc end snapped onto its circle: a bound that does not come from our reader);
* ``"refuse: <text>"``: a ValueError whose message contains <text> and names a line.

``expect`` is what LinuxCNC does with the file and why (its subroutines, parameters or cutter
compensation are refused here by name); ``today`` is what this reader said when the manifest
was written. An entry with ``"pending_reader": true`` waits for a reader that does what
``expect`` says: it is a strict xfail, so it fails loudly once the reader does and the flag is
to be dropped (none is pending since the reader of issue 23).
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from contour_gym.contours.programs import gcode_passes

CORPUS = Path(__file__).parent / "data" / "gcode_corpus"
MANIFEST = json.loads((CORPUS / "MANIFEST.json").read_text())
ENTRIES = MANIFEST["entries"]
REFUSE = "refuse: "


def _params():
    for e in ENTRIES:
        marks = [pytest.mark.xfail(strict=True, reason=f"pending the new reader: today {e['today']!r}")] \
            if e.get("pending_reader") else []
        yield pytest.param(e, id=e["file"], marks=marks)


def _points(piece: dict) -> list:
    return [piece["start"], piece["end"]] + ([piece["centre"]] if "centre" in piece else [])


@pytest.mark.parametrize("entry", list(_params()))
def test_corpus_program_meets_its_expectation(entry):
    path = CORPUS / entry["file"]
    expect = entry["expect"]
    if expect.startswith(REFUSE):
        with pytest.raises(ValueError) as caught:
            gcode_passes(path=path)
        message = str(caught.value)
        assert expect[len(REFUSE):] in message, message
        assert re.search(r"\bline \d+", message), f"the message names no line: {message}"
        return
    assert expect == "accept", f"{entry['file']}: expect must be 'accept' or 'refuse: ...', not {expect!r}"
    passes = gcode_passes(path=path)
    assert passes, "no cutting pass"
    (x_lo, x_hi), (y_lo, y_hi) = entry["xy_range_mm"]
    for k, toolpath in enumerate(passes):
        assert np.all(np.isfinite(toolpath.packed())), f"pass {k}: geometry not finite"
        assert toolpath.programmed_length > 0.0, f"pass {k}: no length"
        for piece in toolpath.params["pieces"]:
            assert all(math.isfinite(v) for p in _points(piece) for v in p), piece
            for x, y in (piece["start"], piece["end"]):
                assert x_lo <= x <= x_hi and y_lo <= y <= y_hi, \
                    f"pass {k}: end point ({x}, {y}) mm outside the file's range {entry['xy_range_mm']}"


def test_manifest_describes_every_file_exactly():
    """Every program in the folder has one entry, and the entry's size is the file's (the
    copies are byte-exact: their SHA-256 is recorded too); the corpus spans >= 10 generators."""
    files = sorted(p.name for p in CORPUS.iterdir() if p.suffix in {".nc", ".ngc", ".gcode", ".tap", ".cnc"})
    assert sorted(e["file"] for e in ENTRIES) == files
    for e in ENTRIES:
        data = (CORPUS / e["file"]).read_bytes()
        assert e["size_bytes"] == len(data), e["file"]
        assert e["sha256"] == hashlib.sha256(data).hexdigest(), e["file"]
        assert e["expect"] == "accept" or e["expect"].startswith(REFUSE), e["file"]
    assert len(ENTRIES) >= 24
    assert len({e["generator_family"] for e in ENTRIES}) >= 10
    plain_accepts = [e for e in ENTRIES if e["expect"] == "accept" and not e.get("pending_reader")]
    assert len(plain_accepts) >= 7


ACCEPTED = [e for e in ENTRIES if e["expect"] == "accept"]


@pytest.mark.parametrize("entry", ACCEPTED, ids=lambda e: e["file"])
def test_corpus_program_plans_within_the_stated_limits(entry):
    """Every pass of every accepted program: total XY acceleration and jerk within 3 % of the
    stated limits and the XY speed within the feed in force, sampled every millisecond (the
    analytic bound of feed.py holds between samples; benchmarks/studies/corpus_plans.py checks
    every 0.1 ms sample), every blend within its tolerance, every reversal an exact stop."""
    from contour_gym.contours.feed import plan_feed
    from contour_gym.contours.plan_check import plan_kinematics

    for path in gcode_passes(path=CORPUS / entry["file"]):
        profile = plan_feed(path)
        k = plan_kinematics(path, profile, dt=1e-3)
        assert k["peak_xy_accel_mm_s2"] <= 1.03 * k["accel_limit_mm_s2"], entry["file"]
        assert k["peak_xy_jerk_mm_s3"] <= 1.03 * k["jerk_limit_mm_s3"], entry["file"]
        assert k["peak_speed_over_feed"] <= 1.0 + 1e-9, entry["file"]
        for j in path.joins:
            assert j.deviation <= j.tolerance, (entry["file"], j)
            assert j.kind != "blend" or j.turn_deg <= 178.0, (entry["file"], j)
