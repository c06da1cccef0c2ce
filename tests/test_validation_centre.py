"""baselines.validation_centre (the command line benchmarks/studies/validation_centre.py) against
hand-computed medians, and its refusals."""
import json
import math
import os

import pytest

import baselines.validation_centre as vc

GAINS = [{"gamma": 10.0, "a": 1.0, "b": 4.0, "kappa": 1.0, "mu": 0.1},
         {"gamma": 40.0, "a": 100.0, "b": 4.0, "kappa": 2.0, "mu": 0.001},
         {"gamma": 20.0, "a": 10.0, "b": 1e6, "kappa": 8.0, "mu": 0.01}]


def _headroom(tmp_path, suite="validation"):
    path = tmp_path / f"headroom_{suite}.json"
    path.write_text(json.dumps({"suite": suite, "cases": [{"case": str(i), "gains": g} for i, g in enumerate(GAINS)]}))
    return str(path)


def test_centre_is_each_gains_median_and_between_is_halfway_in_log_space(tmp_path):
    centre = vc.validation_centre(json.load(open(_headroom(tmp_path))))
    # the middle of three values per gain; an outlier (b = 1e6) does not move it
    assert centre == pytest.approx({"gamma": 20.0, "a": 10.0, "b": 4.0, "kappa": 2.0, "mu": 0.01}, rel=1e-12)
    half = vc.between(centre, {"gamma": 5.0, "a": 1000.0, "b": 1.0, "kappa": 8.0, "mu": 1.0})
    assert half == pytest.approx({"gamma": 10.0, "a": 100.0, "b": 2.0, "kappa": 4.0, "mu": 0.1}, rel=1e-12)
    assert math.log(half["a"]) == pytest.approx((math.log(10.0) + math.log(1000.0)) / 2)


def test_writes_the_folder_whole_and_refuses_the_test_suite_and_a_standing_folder(tmp_path, capsys):
    tuned = tmp_path / "tuned.json"
    tuned.write_text(json.dumps({"gains": {"gamma": 5.0, "a": 1000.0, "b": 1.0, "kappa": 8.0, "mu": 1.0}}))
    out = tmp_path / "centres"
    assert vc.main(["--headroom", _headroom(tmp_path), "--tuned", str(tuned), "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == [".contour-gym.json", "between_centre.json", "meta.json", "report.txt",
                                    "validation_centre.json"]
    assert json.load(open(out / "between_centre.json"))["gains"]["a"] == pytest.approx(100.0)
    meta = json.load(open(out / "meta.json"))
    assert meta["inputs"] == {_headroom(tmp_path): vc_hash(_headroom(tmp_path)), str(tuned): vc_hash(str(tuned))}
    assert meta["command"].startswith("python -m benchmarks.studies.validation_centre --headroom ")
    assert sorted(os.listdir(tmp_path)) == ["centres", "headroom_validation.json", "tuned.json"]
    before = {p: os.path.getmtime(out / p) for p in os.listdir(out)}
    for argv, says in ((["--headroom", _headroom(tmp_path), "--out", str(out)], "already exists"),
                       (["--headroom", _headroom(tmp_path, "test"), "--out", str(tmp_path / "x")], "validation suite only"),
                       (["--headroom", str(tmp_path / "none.json"), "--out", str(tmp_path / "y")], "--headroom"),
                       (["--headroom", _headroom(tmp_path), "--tuned", str(tmp_path / "none.json"),
                         "--out", str(tmp_path / "z")], "--tuned")):
        with pytest.raises(SystemExit):
            vc.main(argv)
        assert says in capsys.readouterr().err
    assert {p: os.path.getmtime(out / p) for p in os.listdir(out)} == before
    assert not any(os.path.exists(tmp_path / d) for d in ("x", "y", "z"))


def vc_hash(path):
    import hashlib

    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def test_the_centres_file_keeps_its_shape(tmp_path):
    """The shipped soft end (benchmarks/results/centres/validation_centre.json) is read back unchanged."""
    text = vc.centre_file("validation", {"gamma": 1.0}, {"headroom": "h.json", "tuned": "t.json"})
    assert json.loads(text) == {"gains": {"gamma": 1.0}, "how": vc.HOW["validation"], "headroom": "h.json",
                                "tuned": "t.json"}
    assert not text.endswith("\n")
