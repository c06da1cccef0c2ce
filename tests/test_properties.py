"""Property-based checks (hypothesis) that keep the classes of issue 10 closed: env kwargs,
actions of any shape and dtype, random toolpaths and splines against a brute force, and
random CSV logs for `score`. Each property holds for every input hypothesis draws: a bad
input is a ValueError naming what is wrong (a CLI exit code 2), a good one runs finite."""
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import contour_gym  # noqa: F401  (registers the envs)
from contour_gym import contours as C
from contour_gym.cli import main
from contour_gym.envs.vector_env import ContouringVectorEnv

from test_contours import brute_distance as brute_distance_curve
from test_toolpath import brute_distance as brute_distance_toolpath, random_toolpath

def examples(n: int):
    """n examples, no deadline (a first env build compiles kernels)."""
    return settings(max_examples=n, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])

# ----------------------------------------------------------------------------- env kwargs
SANE = st.sampled_from([0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0])
NUMBERS = st.one_of(SANE, SANE, SANE, st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12),
                    st.sampled_from([0.0, -1.0, 1e-9, 1e9]))
JUNK = st.sampled_from(["x", "", None, [1, 2], {"foo": 1}, True, 1 + 2j])
GAIN_LISTS = st.lists(st.sampled_from(["gamma", "a", "b", "kappa", "mu", "zeta"]), max_size=6)
TINY_PROGRAM = "G21 G90\nG1 X0 Y0 F1200\nG1 X10 Y0\nG2 X10 Y10 I0 J5\nG1 X0 Y10\nG1 X0 Y0\n"
KWARG_VALUES = {
    "contour": st.one_of(st.sampled_from(["circle", "astroid", "lemniscate", "hypocycloid", "spline", "nope"]), JUNK),
    "contour_kwargs": st.one_of(JUNK, st.dictionaries(st.sampled_from(["a", "r", "n", "radius", "points", "bad"]),
                                                      NUMBERS, max_size=2)),
    "radius": st.one_of(NUMBERS, JUNK),
    "feedrate": st.one_of(NUMBERS, JUNK),
    "omega": st.one_of(NUMBERS, JUNK),
    "revolutions": st.one_of(NUMBERS, JUNK),
    "plant": st.one_of(st.sampled_from(["bench", "lab", "ideal", "nope"]), JUNK),
    "controller": st.one_of(st.sampled_from(["mf-ismc", "ismc", "vg-ccc", "nope"]), JUNK,
                            st.dictionaries(st.sampled_from(["gamma", "a", "kappa", "mu", "foo"]), NUMBERS, max_size=2)),
    "cee": st.one_of(st.sampled_from(["newton", "static", "nope"]), JUNK),
    "decision_period": st.one_of(NUMBERS, JUNK),
    "tuned_gains": st.one_of(GAIN_LISTS, JUNK),
    "gain_span": st.one_of(NUMBERS, JUNK),
    "action_mode": st.one_of(st.sampled_from(["target", "increment", "nope"]), JUNK),
    "hold_band": st.one_of(NUMBERS, JUNK),
    "target_deadband": st.one_of(NUMBERS, JUNK),
    "preset_gains": st.one_of(st.booleans(), JUNK),
    "program_preview": st.one_of(st.booleans(), JUNK),
    "reward": st.one_of(JUNK, st.dictionaries(st.sampled_from(["chatter_weight", "lag_tolerance", "gain_rate_limit",
                                                                "step_cost_max", "nope"]), NUMBERS, max_size=2)),
    "chatter_weight": st.one_of(NUMBERS, JUNK),
    "tracking_weight": st.one_of(NUMBERS, JUNK),
    "preview": st.one_of(st.integers(-2, 12), NUMBERS, JUNK),
    "toolpath_share": st.one_of(NUMBERS, JUNK),
    "log_every": st.one_of(st.integers(-2, 200), JUNK),
    "gcode": st.one_of(st.sampled_from([TINY_PROGRAM, "G1 X1 Y\n", "G5 X1\n", "nonexistent.nc"]), JUNK),
    "pass_index": st.one_of(st.integers(-2, 3), JUNK),
    "blend_tolerance": st.one_of(NUMBERS, JUNK),
    "feedrate_override": st.one_of(NUMBERS, JUNK),
    "suite": st.one_of(st.sampled_from(["fixed", "paper", "randomized", "validation", "test", "nope"]), JUNK),
    "nonsense_kwarg": st.just(1),
}
ENV_IDS = ["contour_gym/Contouring-v1", "contour_gym/Randomized-v2", "contour_gym/PaperSuite-v1",
           "contour_gym/Toolpath-v0"]


@st.composite
def env_configs(draw):
    env_id = draw(st.sampled_from(ENV_IDS))
    # mostly valid keys with mostly odd values, a few at a time, so each draw probes a few edges
    keys = draw(st.lists(st.sampled_from(sorted(KWARG_VALUES)), max_size=3, unique=True))
    return env_id, {k: draw(KWARG_VALUES[k]) for k in keys}


def _finite_steps(env, rng, steps=3):
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(obs))
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        if terminated or truncated:
            obs, _ = env.reset()
            assert np.all(np.isfinite(obs))


@examples(400)
@given(env_configs())
def test_any_env_kwargs_build_a_finite_env_or_raise_a_value_error_naming_one(config):
    """Random env kwargs, valid and not: only a ValueError (never a traceback from numba,
    numpy or the Python type system), whose message names one of the given arguments (or,
    for an infeasible scenario, says so); a built env runs finite observations and rewards."""
    env_id, kwargs = config
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make(env_id, disable_env_checker=True, **kwargs)
            _finite_steps(env, np.random.default_rng(0))
        event("built and ran")
    except ValueError as exc:
        event("refused")
        message = str(exc)
        assert message, "a ValueError with no message"
        # the argument, or a field of a dict argument (a reward field, a contour parameter)
        given = list(kwargs) + [k for v in kwargs.values() if isinstance(v, dict) for k in v]
        named = [k for k in given if k in message] + [w for w in ("infeasible", "feasible", "G-code", "line")
                                                     if w in message]
        assert named, f"{message!r} names none of {sorted(kwargs)}"


# ----------------------------------------------------------------------------- actions
ACTION_DTYPES = st.sampled_from([np.float16, np.float32, np.float64, np.int8, np.int64, np.uint8, np.bool_,
                                 np.complex64, np.complex128, object, "U3"])
ACTION_SHAPES = st.lists(st.integers(0, 6), max_size=3).map(tuple)
ACTION_VALUES = st.one_of(st.floats(-1.0, 1.0), st.floats(allow_nan=True, allow_infinity=True),
                          st.sampled_from([-1.0, 1.0, 0.0]))


def _array(draw, shape, dtype):
    values = draw(st.lists(ACTION_VALUES, min_size=int(np.prod(shape)), max_size=int(np.prod(shape))))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            return np.array(values, dtype=np.float64).reshape(shape).astype(dtype)
        except (ValueError, OverflowError):
            return np.array(values, dtype=object).reshape(shape)


@st.composite
def odd_actions(draw, n_stages, n_gains):
    """Arrays of any shape (the right one often) and dtype, with any values, or other objects."""
    kind = draw(st.sampled_from(["right", "right", "any", "junk"]))
    if kind == "junk":
        return draw(st.one_of(JUNK, st.lists(ACTION_VALUES, max_size=6)))
    right = (n_stages, n_gains) if n_stages > 1 else draw(st.sampled_from([(n_gains,), (1, n_gains)]))
    shape = right if kind == "right" else draw(ACTION_SHAPES)
    return _array(draw, shape, draw(ACTION_DTYPES))


def _acceptable(action, n_stages, n_gains) -> bool:
    """Whether an action must be taken: real numbers (not booleans), all finite, shaped for the stages."""
    a = np.asarray(action, dtype=object if isinstance(action, dict) else None)
    if a.dtype.kind not in "iuf":
        return False
    shapes = [(n_stages, n_gains)] + ([(n_gains,)] if n_stages == 1 else [])
    return a.shape in shapes and bool(np.all(np.isfinite(a.astype(np.float64))))


@pytest.fixture(scope="module", params=[1, 2], ids=["single env", "vector env (2 stages)"])
def env_and_stages(request):
    """Circle-v1 as one env, and the native vector env of two stages."""
    if request.param == 1:
        return gym.make("contour_gym/Circle-v1", disable_env_checker=True, revolutions=0.2), 1
    return ContouringVectorEnv(num_envs=2, revolutions=0.2), 2


@examples(200)
@given(st.data())
def test_any_action_is_taken_finite_or_refused(env_and_stages, data):
    env, stages = env_and_stages
    env.reset(seed=0)
    n = (env.action_space if stages == 1 else env.single_action_space).shape[0]
    action = data.draw(odd_actions(stages, n))
    try:
        obs, reward, terminated, truncated, _ = env.step(action)
    except ValueError as exc:
        assert "action" in str(exc) and not _acceptable(action, stages, n), str(exc)
        return
    assert _acceptable(action, stages, n), f"{action!r} was taken"
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))


# ----------------------------------------------------------------------------- geometry
@examples(60)
@given(st.integers(1, 6), st.sampled_from([0.0, 0.005, 0.05]), st.integers(0, 2**31 - 1))
def test_toolpath_distance_equals_a_brute_force_for_any_path(n_pieces, tolerance, seed):
    rng = np.random.default_rng(seed)
    pieces = random_toolpath(rng, n_pieces)  # lines and arcs, each from where the last ended
    try:
        path = C.toolpath(pieces, tolerance)
    except ValueError:  # a degenerate draw (a reversal the blend cannot round, a zero-length piece) is refused
        return
    xy = path.point(np.linspace(0, 2 * math.pi, 400))
    lo, hi = xy.min(0), xy.max(0)
    pts = np.vstack([rng.uniform(lo - 3, hi + 3, (8, 2)),
                     path.point(rng.uniform(0, 2 * math.pi, 4)) + rng.normal(0, 0.02, (4, 2))])
    for p, d in zip(pts, path.distance(pts)):
        assert d == pytest.approx(brute_distance_toolpath(path, p), abs=1e-9)


@examples(25)
@given(st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=4, max_size=12),
       st.booleans(), st.integers(0, 2**31 - 1))
def test_spline_distance_equals_a_brute_force_or_the_points_are_refused(points, closed, seed):
    try:
        curve = C.make("spline", points=points, closed=closed)
    except ValueError as exc:
        assert "points" in str(exc)
        return
    packed = curve.packed()
    assert np.all(np.isfinite(packed))
    rng = np.random.default_rng(seed)
    xy = curve.point(np.linspace(0, 2 * math.pi, 200))
    assume(np.ptp(xy, axis=0).max() > 1.0)  # a curve too small to be a toolpath tells nothing here
    pts = rng.uniform(xy.min(0) - 2, xy.max(0) + 2, (6, 2))
    _, d = curve.closest(pts)
    np.testing.assert_allclose(d, brute_distance_curve(curve, pts, n=40000), rtol=0, atol=1e-7)


# ----------------------------------------------------------------------------- score logs
CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-5, 5).map(str),
                  st.sampled_from(["", "x", " 1", "1e400", "nan", '"2"']))


@st.composite
def csv_logs(draw):
    header = draw(st.one_of(st.sampled_from(["t,x,y", "time_s,x_mm,y_mm", "x,y", "t,x,y,z", "", "t;x;y"]),
                            st.lists(st.sampled_from(["t", "x", "y", "q", ""]), max_size=4).map(",".join)))
    width = draw(st.integers(1, 4))
    rows = draw(st.lists(st.lists(CELLS, min_size=width, max_size=width).map(",".join), max_size=30))
    return "\n".join([header] + rows) + draw(st.sampled_from(["", "\n"]))


@examples(120)
@given(csv_logs())
def test_score_of_any_csv_log_ends_with_a_result_or_exit_code_2(tmp_path_factory, text):
    log = tmp_path_factory.mktemp("log") / "log.csv"
    log.write_text(text)
    try:
        code = main(["score", str(log), "--contour", "circle", "--radius", "10", "--json"])
    except SystemExit as stop:  # argparse's own refusals
        code = stop.code
    assert code in (0, 2)


@examples(40)
@given(st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=40), st.floats(1.0, 50.0))
def test_score_of_points_off_a_circle_is_their_radial_offset(tmp_path_factory, capsys, offsets, radius):
    """An analytic truth: a point at radius R + d is |d| from the circle of radius R."""
    import json

    t = np.arange(len(offsets)) * 0.01
    theta = np.linspace(0.0, 5.0, len(offsets))
    r = radius + np.array(offsets)
    log = tmp_path_factory.mktemp("log") / "log.csv"
    np.savetxt(log, np.column_stack([t, r * np.cos(theta), r * np.sin(theta)]), delimiter=",", header="t,x,y",
               comments="", fmt="%.17g")
    capsys.readouterr()
    assert main(["score", str(log), "--contour", "circle", "--radius", repr(radius), "--exclude-before", "0",
                 "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    errs = np.abs(offsets)
    assert got["samples"] == len(offsets)
    assert got["contour_error_ave_um"] == pytest.approx(1e3 * errs.mean(), rel=1e-6, abs=1e-6)
    assert got["contour_error_max_um"] == pytest.approx(1e3 * errs.max(), rel=1e-6, abs=1e-6)
