"""The command line: score a recorded trajectory, reproduce (quick) and its JSON contract."""
import json
import math
import os

import numpy as np
import pytest

from contour_gym.cli import main
from contour_gym.output_folder import MARKER, write_marker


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
    err = capsys.readouterr().err
    assert "has no y column (one of y, y_mm" in err and "--columns T,X,Y" in err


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
    assert set(f11) >= {"preset", "reading", "iterations", "delta_max_um", "delta_ave_um"}
    f12 = data["fig12"][0]
    assert set(f12) >= {"preset", "reading", "K", "static", "newton"} and set(f12["static"]) == {"delta_max_um", "delta_ave_um"}
    f13 = data["fig13"][0]
    assert f13["set"] in ("R_pi", "R_2pi")
    # each figure says which reading of the CEE it uses, and the rows carry that reading's name
    readings = data["readings"]
    assert set(readings) == {"fig11", "fig12", "fig13", "astroid"}
    for fig in readings:
        assert {r["reading"] for r in data[fig]} == {readings[fig]["name"]}, fig
        assert set(readings[fig]) >= {"warm_start", "step_fraction", "static_cee", "guards", "why"}
    assert {r["static_cee"] for r in data["fig12"]} == {readings["fig12"]["static_cee"]}
    assert set(data["summary"]["bench"]) >= {"fig11_shape", "fig12", "fig12_verdict"}
    header = (out / "fig11.csv").read_text().splitlines()[0].split(",")
    assert "reading" in header
    for ctrl in ("mf", "vg", "ismc"):
        assert {"contour_error_max_um", "contour_error_ave_um", "contour_error_true_max_um",
                "contour_error_true_ave_um", "tracking_rms_um", "chatter_v_per_sample", "saturation_fraction",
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
    assert main(["evaluate", "--plant", "factory", "--out", str(tmp_path / "out"), "--no-plots"]) == 2
    assert "plant" in capsys.readouterr().err and os.listdir(tmp_path) == []


SLOT = os.path.join(os.path.dirname(__file__), "..", "contour_gym", "shipped", "toolpaths", "slot.nc")


def test_run_simulates_a_program_and_writes_its_files_whole(tmp_path, capsys):
    import gymnasium as gym

    out = tmp_path / "slot"
    assert main(["run", SLOT, "--policy", "reference", "--plant", "bench", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "contour error eps* ave / max (measured position)" in printed and "{" not in printed
    assert sorted(os.listdir(out)) == [MARKER, "error_and_feed.png", "path_error.png", "run.json", "trajectory.csv"]
    run = json.loads((out / "run.json").read_text())
    # the same run through the env: Toolpath-v0 on the program, the zero action, the same noise seed
    env = gym.make("contour_gym/Toolpath-v0", gcode=SLOT, plant="bench")
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(np.zeros(5, np.float32))
        if term or trunc:
            break
    assert run["metrics"]["contour_error_ave_um"] == pytest.approx(1e3 * info["metrics"]["contour_error_ave"], rel=1e-12)
    assert isinstance(run["notes"], list)  # what the reader ignored, once per kind (none in this program)
    feed = run["feed_profile"]
    assert feed["peak_xy_speed_mm_s"] == pytest.approx(25.0, rel=1e-9)  # F1500 mm/min
    # the XY motion (not only the path parameter's) within the stated limits
    assert feed["peak_xy_accel_mm_s2"] <= feed["accel_limit_mm_s2"] * (1 + 1e-9) == 1000.0 * (1 + 1e-9)
    assert feed["peak_xy_jerk_mm_s3"] <= feed["jerk_limit_mm_s3"] * (1 + 1e-9)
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


def test_score_of_a_run_trajectory_gives_the_runs_metrics_from_a_file_and_from_stdin(tmp_path, capsys, monkeypatch):
    import io

    run_dir = tmp_path / "run"
    assert main(["run", SLOT, "--out", str(run_dir), "--log-every", "1"]) == 0  # every 0.1 ms sample
    capsys.readouterr()
    run = json.loads((run_dir / "run.json").read_text())["metrics"]
    log = str(run_dir / "trajectory.csv")
    assert main(["score", log, "--gcode", SLOT, "--json"]) == 0
    scored = json.loads(capsys.readouterr().out)
    # the programmed path and every sample (a program's metrics count from the first): the same figures
    assert scored["contour_error_ave_um"] == pytest.approx(run["contour_error_ave_um"], abs=1e-6)
    assert scored["contour_error_max_um"] == pytest.approx(run["contour_error_max_um"], abs=1e-6)
    # standard input is read once, whole: every row is scored
    rows = (run_dir / "trajectory.csv").read_text()
    monkeypatch.setattr("sys.stdin", io.StringIO(rows))
    assert main(["score", "-", "--gcode", SLOT, "--json"]) == 0
    piped = json.loads(capsys.readouterr().out)
    assert piped["samples"] == scored["samples"] == len(rows.splitlines()) - 1
    # the table, not a dict, and the plots, written whole
    assert main(["score", log, "--gcode", SLOT, "--out", str(tmp_path / "score")]) == 0
    printed = capsys.readouterr().out
    assert "contour error eps* ave" in printed and "{" not in printed
    assert sorted(os.listdir(tmp_path / "score")) == [MARKER, "error_and_feed.png", "path_error.png", "score.json"]


def test_score_registers_a_shifted_and_turned_log(tmp_path, capsys):
    """A log of points exactly on the pocket outline, turned by 0.3 degrees and shifted by
    (1.5, -0.7) mm: the fit recovers the motion and the error drops to nothing."""
    from contour_gym import contours

    pocket = os.path.join(os.path.dirname(SLOT), "pocket.nc")
    path = contours.from_gcode(pocket, blend_tolerance=0.0)
    theta = np.linspace(0.02, 2 * math.pi - 0.02, 3000)
    xy = path.point(theta)
    a = math.radians(0.3)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    moved = (xy - [1.5, -0.7]) @ R  # the inverse motion: the fit must rotate by a, then shift by (1.5, -0.7)
    log = tmp_path / "machine.csv"
    np.savetxt(log, np.column_stack([np.linspace(0, 3, len(theta)), moved]), delimiter=",",
               header="time_s,x_mm,y_mm", comments="")
    assert main(["score", str(log), "--gcode", pocket, "--json"]) == 0
    raw = json.loads(capsys.readouterr().out)
    assert raw["contour_error_max_um"] > 100
    assert main(["score", str(log), "--gcode", pocket, "--register", "--json"]) == 0
    fit = json.loads(capsys.readouterr().out)
    assert fit["registration"]["rotation_rad"] == pytest.approx(a, abs=1e-9)
    assert fit["registration"]["offset_x_mm"] == pytest.approx(1.5, abs=1e-7)
    assert fit["registration"]["offset_y_mm"] == pytest.approx(-0.7, abs=1e-7)
    assert fit["contour_error_max_um"] < 1e-4


@pytest.mark.parametrize("content, message", [
    (None, "does not exist"),
    ("", "empty"),
    ("t,x,y\n", "no data rows"),
    ("clock,x,y\n0,1,2\n", "has no time column"),
    ("t,x,y\n0,1,a\n", "is not numbers"),
    ("t,x,y\n1,0,0\n0,0,0\n", "time must not decrease"),
])
def test_score_refuses_bad_logs_with_a_clear_message(tmp_path, capsys, content, message):
    log = tmp_path / "log.csv"
    if content is not None:
        log.write_text(content)
    assert main(["score", str(log), "--gcode", SLOT]) == 2
    assert message in capsys.readouterr().err


def test_score_names_columns_and_refuses_a_folder_or_two_targets(tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text("T,X,Y\n0,10,0\n1,0,10.001\n")
    assert main(["score", str(log), "--contour", "circle", "--radius", "10", "--columns", "T,X,Y",
                 "--exclude-before", "0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["contour_error_max_um"] == pytest.approx(1.0, abs=1e-6)
    assert main(["score", str(tmp_path), "--gcode", SLOT]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main(["score", str(log), "--gcode", SLOT, "--contour", "circle"]) == 2
    assert "give one of --contour" in capsys.readouterr().err


def test_evaluate_refuses_a_standing_output_before_running_and_replaces_it_whole(tmp_path, capsys, monkeypatch):
    import baselines.evaluation as evaluation

    ran = []
    real = evaluation.evaluate
    monkeypatch.setattr(evaluation, "evaluate", lambda *a, **k: ran.append(1) or real(*a, **k))
    as_file = tmp_path / "results.json"
    as_file.write_text("mine")
    assert main(["evaluate", "--policy", "reference", "--suite", "toolpath", "--seeds", "1", "--no-plots",
                 "--no-progress", "--out", str(as_file)]) == 2
    assert "is a file" in capsys.readouterr().err and as_file.read_text() == "mine" and not ran
    out = tmp_path / "eval"
    out.mkdir()
    (out / "paired_differences.csv").write_text("stale")
    assert main(["evaluate", "--policy", "reference", "--suite", "toolpath", "--seeds", "1", "--no-plots",
                 "--no-progress", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err and not ran
    assert os.listdir(out) == ["paired_differences.csv"]
    # --force replaces only a folder contour-gym wrote: this one is the user's, and stays
    assert main(["evaluate", "--policy", "reference", "--suite", "toolpath", "--seeds", "1", "--no-plots",
                 "--no-progress", "--out", str(out), "--force"]) == 2
    assert "not written by contour-gym" in capsys.readouterr().err and not ran
    assert os.listdir(out) == ["paired_differences.csv"]
    write_marker(str(out), "evaluate")  # as an earlier evaluation left it
    assert main(["evaluate", "--policy", "reference", "--suite", "toolpath", "--seeds", "1", "--no-plots",
                 "--no-progress", "--out", str(out), "--force"]) == 0
    assert ran and sorted(os.listdir(out)) == [MARKER, "evaluate.csv", "evaluate.json"]  # the stale file is gone
    assert sorted(os.listdir(tmp_path)) == ["eval", "results.json"]


@pytest.mark.parametrize("n", ["3.7", "inf"])
def test_score_refuses_a_non_integer_cusp_count(tmp_path, capsys, n):
    log = tmp_path / "log.csv"
    log.write_text("t,x,y\n0,1,0\n")
    with pytest.raises(SystemExit) as stop:
        main(["score", str(log), "--contour", "hypocycloid", "--r", "2", "--n", n])
    assert stop.value.code == 2 and f"--n: invalid int value: '{n}'" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--scenarios", "0"], "scenarios = 0 must be an integer in [1, 1000]"),
    (["--storage", "notaurl://x"], "storage = 'notaurl://x' cannot be opened"),
    (["--trials", "-1"], "trials = -1 must be an integer >= 0"),
    (["--trials", "0"], "trials = 0 reads a study back, but"),  # no study to read in a new --out
])
def test_tune_gains_refuses_bad_arguments_before_writing(tmp_path, capsys, args, message):
    assert main(["tune-gains", "--trials", "1", "--no-progress", "--out", str(tmp_path / "tune"), *args]) == 2
    assert message in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_every_option_is_documented_with_its_default_and_version_and_module_run(capsys):
    import argparse
    import subprocess
    import sys

    from contour_gym import __version__
    from contour_gym.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        assert p.formatter_class is argparse.ArgumentDefaultsHelpFormatter, name
        for action in p._actions:
            assert action.help, f"{name} {action.option_strings or action.dest} has no help text"
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"contour-gym {__version__}"
    out = subprocess.run([sys.executable, "-m", "contour_gym", "evaluate", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "(default: test)" in out.stdout
    root = os.path.join(os.path.dirname(__file__), "..")
    assert "MIT License" in open(os.path.join(root, "LICENSE")).read()
    assert os.path.isfile(os.path.join(root, "contour_gym", "py.typed"))


def test_a_first_use_says_it_compiles_once(tmp_path, monkeypatch):
    """With an empty numba cache the first import says it will compile; once a step has filled
    the cache (in the folders contour_gym.kernels names for it), the next import is silent."""
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    code = "import contour_gym, gymnasium as gym, numpy as np\n" \
           "e = gym.make('contour_gym/Circle-v1'); e.reset(seed=0); e.step(np.zeros(5, np.float32))"
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert first.returncode == 0 and "compiling the jitted kernels" in first.stderr
    again = subprocess.run([sys.executable, "-c", "import contour_gym.envs"], capture_output=True, text=True, env=env)
    assert again.returncode == 0 and "compiling" not in again.stderr
    from contour_gym.kernels import _cache_dirs

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert any(_cache_dirs()[0].glob("loop.*.nbi"))  # where numba itself wrote the loop's code
