"""The command line: score a recorded trajectory, reproduce (quick) and its JSON contract."""
import json
import math
import os

import numpy as np
import pytest

from contour_gym.cli import main


def test_score_a_circle_trajectory_with_a_known_radial_error(tmp_path, capsys):
    t = np.linspace(0.0, 2.0, 2001)
    offset = 0.002 + 0.001 * np.sin(5 * t)  # mm, the exact contour error of each sample
    x = (10.0 + offset) * np.cos(math.pi * t)
    y = (10.0 + offset) * np.sin(math.pi * t)
    log = tmp_path / "run.csv"
    np.savetxt(log, np.column_stack([t, x, y, np.zeros_like(t)]), delimiter=",", header="t,x,y,u", comments="")
    assert main(["score", str(log), "--contour", "circle", "--radius", "10", "--json",
                 "--exclude-before", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    keep = t >= 0.5
    assert out["contour_error_max"] == pytest.approx(offset[keep].max(), abs=1e-12)
    assert out["contour_error_ave"] == pytest.approx(offset[keep].mean(), abs=1e-12)
    assert out["samples"] == keep.sum()


def test_score_rejects_a_file_without_the_columns(tmp_path, capsys):
    log = tmp_path / "bad.csv"
    log.write_text("time,x\n0,1\n")
    assert main(["score", str(log), "--contour", "circle", "--radius", "10"]) == 2
    assert "t, x, y" in capsys.readouterr().err


def test_score_rejects_a_bad_contour_parameter(tmp_path, capsys):
    log = tmp_path / "run.csv"
    log.write_text("t,x,y\n0,1,0\n")
    assert main(["score", str(log), "--contour", "circle", "--radius", "-1"]) == 2
    assert "radius" in capsys.readouterr().err


def test_reproduce_quick_writes_the_json_contract(tmp_path):
    out = tmp_path / "rep"
    assert main(["reproduce", "--quick", "--out", str(out), "--no-progress"]) == 0
    data = json.loads((out / "reproduce.json").read_text())
    f11 = data["fig11"][0]
    assert set(f11) >= {"preset", "iterations", "delta_max_um", "delta_ave_um"}
    f12 = data["fig12"][0]
    assert set(f12) >= {"preset", "K", "static", "newton"} and set(f12["static"]) == {"delta_max_um", "delta_ave_um"}
    f13 = data["fig13"][0]
    assert f13["set"] in ("R_pi", "R_2pi")
    for ctrl in ("mf", "vg", "ismc"):
        assert {"contour_error_max_um", "contour_error_ave_um", "contour_error_true_max_um",
                "contour_error_true_ave_um", "tracking_rms_um", "chatter_v", "saturation_fraction",
                "u_peak_v"} <= set(f13[ctrl])
    ast = data["astroid"][0]
    assert set(ast) >= {"preset", "controller", "cee", "delta_max_um", "delta_ave_um",
                        "contour_error_max_um", "contour_error_ave_um"}
    sw = data["cee_sweep"][0]
    assert set(sw) >= {"contour", "lag_mm", "cee", "delta_max_um", "delta_ave_um"}
    assert {r["preset"] for r in data["fig13"]} == {"ideal", "lab", "bench"}
    assert all(r["feasible"] for r in data["feasibility"])  # every paper and held-out case, every preset
    assert set(data["calibration"]["fitted"]) <= {"stiction_excess", "drive_bandwidth", "cee_delay_samples",
                                                  "force_ripple", "friction_ripple"}
    for name in ("fig11.png", "fig12.png", "fig13.png", "fig17_lab.png", "fig16_ideal.png", "fig13.csv",
                 "cee_sweep.csv"):
        assert os.path.getsize(out / name) > 1000, name
    # every number in the file is finite
    def walk(x):
        if isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
        elif isinstance(x, float):
            assert math.isfinite(x)
    walk(data)


def test_evaluate_and_tune_gains_default_to_the_bench_plant():
    from contour_gym.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["evaluate"]).plant == "bench"
    assert parser.parse_args(["tune-gains"]).plant == "bench"
    assert parser.parse_args(["evaluate", "--plant", "lab"]).plant == "lab"


def test_evaluate_rejects_an_unknown_plant(tmp_path, capsys):
    assert main(["evaluate", "--plant", "factory", "--out", str(tmp_path), "--no-plots"]) == 2
    assert "plant" in capsys.readouterr().err


SLOT = os.path.join(os.path.dirname(__file__), "..", "contour_gym", "shipped", "toolpaths", "slot.nc")


def test_run_simulates_a_program_and_writes_its_files_whole(tmp_path, capsys):
    import gymnasium as gym

    out = tmp_path / "slot"
    assert main(["run", SLOT, "--policy", "reference", "--plant", "bench", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "contour error eps* ave / max (measured position)" in printed and "{" not in printed
    assert sorted(os.listdir(out)) == ["error_and_feed.png", "path_error.png", "run.json", "trajectory.csv"]
    run = json.loads((out / "run.json").read_text())
    # the same run through the env: Toolpath-v0 on the program, the zero action, the same noise seed
    env = gym.make("contour_gym/Toolpath-v0", gcode=SLOT, plant="bench")
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(np.zeros(5, np.float32))
        if term or trunc:
            break
    assert run["metrics"]["contour_error_ave_um"] == pytest.approx(1e3 * info["metrics"]["contour_error_ave"], rel=1e-12)
    feed = run["feed_profile"]
    assert feed["peak_speed_mm_s"] == pytest.approx(25.0, rel=1e-9)  # F1500 mm/min
    assert feed["peak_accel_mm_s2"] <= 1000.0 * 1.01 and feed["peak_jerk_mm_s3"] <= 50_000.0 * 1.01
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    # the last row (1 kHz) is within a millisecond of the end, where the feed comes to rest
    assert rows.shape[1] == 12 and rows[-1, 11] == pytest.approx(feed["length_mm"], abs=1e-3)
    # a second run into the same folder is refused and touches nothing; --force replaces it whole
    before = {p: os.stat(out / p).st_mtime_ns for p in os.listdir(out)}
    assert main(["run", SLOT, "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert {p: os.stat(out / p).st_mtime_ns for p in os.listdir(out)} == before
    assert main(["run", SLOT, "--out", str(out), "--force", "--pass-index", "1"]) == 0
    assert json.loads((out / "run.json").read_text())["pass_index"] == 1
    assert sorted(os.listdir(tmp_path)) == ["slot"]  # no temporary folder left behind


@pytest.mark.parametrize("args, message", [
    (["missing.nc"], "is not a file"),
    ([SLOT, "--policy", "nope"], "policy = 'nope'"),
    ([SLOT, "--plant", "moon"], "plant = 'moon'"),
    ([SLOT, "--pass-index", "5"], "pass_index = 5 must be an integer in"),
    ([SLOT, "--blend-tolerance", "-1"], "blend_tolerance = -1"),
])
def test_run_refuses_bad_arguments_before_writing(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(["run", *args, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and os.listdir(tmp_path) == []
