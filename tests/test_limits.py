"""Issue 21: programs whose run length, feed or move length is out of range are refused with a
message before any large allocation (checked under a 2 GiB address-space limit in a child
process); paths are paths and text is text; a repeated policy is refused; registration
converges and says whether it did; the env kwargs a validation env takes."""
import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.contours.gcode import MAX_MOVE_MM, MIN_FEED_MM_S, cutting_moves, program_source, read_program

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SLOT = os.path.join(ROOT, "contour_gym", "shipped", "toolpaths", "slot.nc")

CHILD = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))  # 2 GiB: no run-length array fits
    from baselines.program_run import simulate_program
    try:
        simulate_program(sys.argv[1], feedrate_override=float(sys.argv[2]))
    except ValueError as exc:
        print(exc)
        sys.exit(3)
    sys.exit(0)
""")


def _refused(program: str, override: float = 1.0) -> str:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", CHILD, program, repr(override)], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=240)
    assert done.returncode == 3, done.stdout + done.stderr  # a ValueError, not a MemoryError
    assert time.perf_counter() - start < 120
    return done.stdout


@pytest.mark.parametrize("case", ["slow feed", "override", "long move", "long run"])
def test_programs_out_of_range_are_refused_quickly_with_bounded_memory(tmp_path, case):
    if case == "override":
        message = _refused(SLOT, 1e-6)
        assert "slot.nc" in message and "feedrate_override = 1e-06" in message and "[0.0004, 10]" in message
        return
    text = {"slow feed": "G1 X0 Y0 F600\nG1 X10 F0.0001\n",  # 298 GiB on main
            "long move": "G1 X0 Y0 F600\nG1 X100000000\n",  # 1e8 mm
            "long run": "G1 X0 Y0 F600\nG1 X1900 F30\nG1 Y1900\n"}[case]  # 3800 mm at 0.5 mm/s: 7600 s
    program = tmp_path / "part.nc"
    program.write_text(text)
    message = _refused(str(program))
    assert str(program) in message
    if case == "slow feed":
        assert "line 2: F0.0001" in message and "[0.01, 10000] mm/s" in message and "raise F" in message
    elif case == "long move":
        assert "line 2: G1 moves 1e+08 mm" in message and f"at most {MAX_MOVE_MM:g} mm" in message
    else:
        assert "7600 s" in message and "at most 360 s" in message and "feedrate_override" in message


def test_a_feed_at_the_limits_is_accepted():
    assert cutting_moves(text="G1 X1 F0.6")[0].feed == pytest.approx(MIN_FEED_MM_S)
    with pytest.raises(ValueError, match=r"line 1: F0.5 is a path speed of 0.008333 mm/s"):
        cutting_moves(text="G1 X1 F0.5")
    with pytest.raises(ValueError, match=r"in/min"):
        cutting_moves(text="G20 G1 X1 F0.01")
    assert cutting_moves(text=f"G1 X{MAX_MOVE_MM:g} F600")[0].length == MAX_MOVE_MM


# ----------------------------------------------------------------------------- paths are paths
PROGRAM = "G1 X10 F600\nG1 Y5\n"


def test_a_path_holding_a_newline_is_read_as_a_file(tmp_path):
    folder = tmp_path / "odd\nname"
    folder.mkdir()
    f = folder / "part.nc"
    f.write_text(PROGRAM)
    for source in (str(f), f):
        assert program_source(source) == (PROGRAM, str(f))
    assert read_program(path=str(f)) == PROGRAM
    assert contours.from_gcode_file(str(f)).pieces == contours.from_gcode_text(PROGRAM).pieces


def test_text_is_text_and_a_missing_path_is_named(tmp_path):
    f = tmp_path / "G1 X1 F600"  # a file whose name is a program: text= is still text
    f.write_text(PROGRAM)
    assert read_program(text="G1 X1 F600") == "G1 X1 F600"
    assert read_program(str(f)) == PROGRAM
    with pytest.raises(ValueError, match=r"G-code file '.*missing.nc' does not exist"):
        read_program(path=str(tmp_path / "missing.nc"))
    with pytest.raises(ValueError, match=r"names no file .* pass text="):  # ambiguous: refused
        read_program("missing.nc")
    with pytest.raises(ValueError, match=r"names no file"):
        contours.from_gcode("parts/square")
    with pytest.raises(ValueError, match=r"is a folder"):
        read_program(path=str(tmp_path))
    with pytest.raises(ValueError, match=r"give the G-code program one way: .* got source, text"):
        read_program("G1 X1 F600", text="G1 X1 F600")
    # the older positional forms keep working: one-line text, text with a newline, a comment with '/'
    assert len(cutting_moves("G1 X1 F600 (1/2 inch)")) == 1
    assert len(contours.gcode_passes(PROGRAM)) == 1


def test_errors_in_a_file_name_the_file(tmp_path):
    f = tmp_path / "bad.nc"
    # G41 (cutter compensation) is refused; G18 was the example until the reader took G18 G0/G1 moves
    f.write_text("G1 X1 F600\nG41\n")
    with pytest.raises(ValueError, match=r"^G-code file '.*bad.nc': line 2: G41"):
        contours.from_gcode(str(f))
    with pytest.raises(ValueError, match=r"^line 2: G41"):
        contours.from_gcode(text="G1 X1 F600\nG41\n")


# ----------------------------------------------------------------------------- evaluate
def test_evaluate_refuses_a_repeated_policy_before_running():
    from baselines.evaluation import evaluate

    with pytest.raises(ValueError, match=r"policy 'reference' is given 2 times .*name each policy once"):
        evaluate(["reference", "tuned", "reference"], seeds=1)


# ----------------------------------------------------------------------------- registration
def _turned_log(path, angle=-0.0100, offset=(0.5, -0.3), n=3000, noise=0.0):
    """Points of ``path`` moved by the inverse of (rotation ``angle`` about the origin, then
    ``offset``): the fit must find (angle, offset)."""
    xy = path.point(np.linspace(0.0, 2 * np.pi, n, endpoint=False))
    xy = xy + noise * np.random.default_rng(0).standard_normal(xy.shape)
    c, s = np.cos(angle), np.sin(angle)
    return (xy - np.asarray(offset)) @ np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("name", ["pocket", "star", "gear"])
def test_registration_recovers_a_known_rigid_motion_and_says_it_converged(name):
    from contour_gym.envs.toolpaths import program_path
    from contour_gym.sim.log_score import register_rigid

    path = contours.from_gcode(path=program_path(name), blend_tolerance=0.0)
    fit = register_rigid(path, _turned_log(path))
    assert fit["rotation_rad"] == pytest.approx(-0.0100, abs=1e-6)
    assert (fit["offset_x_mm"], fit["offset_y_mm"]) == pytest.approx((0.5, -0.3), abs=1e-6)
    assert fit["converged"] and fit["iterations"] < 20 and fit["final_step_mm"] <= 1e-9


def test_registration_of_a_noisy_log_converges():
    from contour_gym.sim.log_score import register_rigid

    path = contours.make("lemniscate", a=30.0)
    fit = register_rigid(path, _turned_log(path, noise=0.002))  # 2 um of noise
    assert fit["converged"] and fit["iterations"] < 50
    assert fit["rotation_rad"] == pytest.approx(-0.0100, abs=1e-4)


def test_score_reports_the_registration_and_warns_when_it_stops_unconverged(tmp_path, capsys, monkeypatch):
    import json

    from contour_gym import cli
    from contour_gym.envs.toolpaths import program_path
    from contour_gym.sim import log_score

    pocket = program_path("pocket")
    path = contours.from_gcode(path=pocket, blend_tolerance=0.0)
    moved = _turned_log(path)
    log = tmp_path / "machine.csv"
    np.savetxt(log, np.column_stack([np.linspace(0, 3, len(moved)), moved]), delimiter=",",
               header="time_s,x_mm,y_mm", comments="")
    assert cli.main(["score", str(log), "--gcode", pocket, "--register"]) == 0
    printed = capsys.readouterr()
    assert "converged in" in printed.out and "warning" not in printed.err
    monkeypatch.setattr(log_score, "MAX_ITERATIONS", 1)
    assert cli.main(["score", str(log), "--gcode", pocket, "--register", "--json", "--out", str(tmp_path / "s")]) == 0
    printed = capsys.readouterr()
    assert "warning: the registration stopped unconverged after 1 iterations" in printed.err
    for record in (json.loads(printed.out)["registration"],
                   json.load(open(tmp_path / "s" / "score.json"))["registration"]):
        assert record["converged"] is False and record["iterations"] == 1 and "unconverged" in record["warning"]


# ----------------------------------------------------------------------------- train on what the envs take
TRAINING = [
    ("Toolpath-v0 with a program", {"suite": "toolpath", "gcode": SLOT, "pass_index": 1, "blend_tolerance": 0.02,
                                    "feedrate_override": 0.8}),
    ("Toolpath-v0, shipped programs", {"suite": "toolpath", "blend_tolerance": 0.0, "feedrate_override": 1.2}),
    ("Randomized with programs", {"suite": "randomized", "toolpath_share": 0.5}),
]


@pytest.mark.parametrize("label, scenario", TRAINING, ids=[t[0] for t in TRAINING])
def test_a_validation_env_is_built_from_any_training_env(label, scenario):
    from contour_gym.envs.options import build_task, split_env_kwargs, validation_env_kwargs

    task = {"decision_period": 0.02, "program_preview": True, "tracking_weight": 2.0, "action_mode": "target"}
    kwargs = dict(scenario, **task)
    assert split_env_kwargs(kwargs) == (scenario, task)
    build_task(num_stages=2, **kwargs)  # the training env
    evaluation = validation_env_kwargs(kwargs)
    assert evaluation == dict(task, suite="validation", plant="bench")
    validation = build_task(num_stages=3, **evaluation)  # the validation env: its own cases, the same task
    assert validation.decision_period == 0.02 and validation.program_preview
    assert validation_env_kwargs(kwargs, suite="toolpath-test")["suite"] == "toolpath-test"
    with pytest.raises(ValueError, match=r"env argument 'gcodes' is not one of"):
        split_env_kwargs({"gcodes": SLOT})
    with pytest.raises(ValueError, match=r"suite"):
        validation_env_kwargs(kwargs, suite="toolpath")


def test_an_agents_program_arguments_yield_to_runs(monkeypatch):
    """An agent trained on a program with its own blend and override: run's arguments win, its
    task (here a decision period and a reward weight) is kept, and nothing collides."""
    import baselines.policies as P
    from baselines.program_run import RUN_ARGUMENTS, policy_task_kwargs, simulate_program

    recorded = {"suite": "toolpath", "gcode": "elsewhere.nc", "blend_tolerance": 0.05, "feedrate_override": 0.5,
                "plant": "lab", "controller": "mf-ismc", "decision_period": 0.02, "tracking_weight": 2.0}
    kwargs = P.agent_task_kwargs(recorded)
    assert kwargs == {"decision_period": 0.02, "tracking_weight": 2.0}
    assert policy_task_kwargs({"blend_tolerance": 0.05, "preview": 3}) == {"preview": 3}
    assert "blend_tolerance" in RUN_ARGUMENTS and "feedrate_override" in RUN_ARGUMENTS
    reference = P.make_policy("reference")
    agent = P.NamedPolicy("agent:fake", "mf-ismc", reference.tuned_gains, reference.policy,
                          dict(kwargs, blend_tolerance=0.05, feedrate_override=0.5))  # an older record's form
    monkeypatch.setattr(P, "make_policy", lambda spec: agent)
    result, rows, task = simulate_program(SLOT, policy="agent:fake", pass_index=1, blend_tolerance=0.0,
                                          feedrate_override=2.0)
    assert result["blend_tolerance_mm"] == 0.0 and result["feedrate_override"] == 2.0
    assert task.decision_period == 0.02 and len(rows) > 10
