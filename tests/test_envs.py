"""The Gymnasium environments: checkers, determinism, extremes, vector env, reference policy, rendering."""
import itertools
import pickle

import gymnasium as gym
import numpy as np
import pytest

import contour_gym
from contour_gym.sim.config import ControllerConfig
from contour_gym.envs import ENV_IDS, FAMILY_ENV_IDS, ContouringEnv, ContouringVectorEnv
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec

IDS = list(ENV_IDS) + list(FAMILY_ENV_IDS)


def run_episode(env, actions, seed):
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id,kwargs", [(i, {}) for i in IDS] +
                         [("contour_gym/Randomized-v1", {"action_mode": "increment"}),
                          ("contour_gym/Randomized-v1", {"preset_gains": True, "target_deadband": 0.3}),
                          ("contour_gym/Toolpath-v0", {"preset_gains": True, "program_preview": True}),
                          ("contour_gym/Machining-v0", {"action_mode": "sets"})])
def test_gymnasium_and_sb3_checkers_pass(env_id, kwargs):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, **kwargs)  # with the passive env checker enabled
    env.reset(seed=0)
    env.step(env.action_space.sample())
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)


def test_registration_forms():
    env = gym.make("contour_gym:contour_gym/Circle-v1")
    assert isinstance(env.unwrapped, ContouringEnv)
    venv = gym.make_vec("contour_gym/Circle-v1", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv, ContouringVectorEnv) and venv.num_envs == 3
    env = gym.make("contour_gym/Circle-v1", radius=10.0, feedrate=31.4, plant="lab")
    assert env.reset(seed=0)[1]["contour"] == {"name": "circle", "params": {"radius": 10.0}}


@pytest.mark.parametrize("env_id", ["contour_gym/Circle-v1", "contour_gym/Randomized-v1"])
def test_same_seed_same_episode_and_other_seed_differs(env_id):
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (60, env.action_space.shape[0])).astype(np.float32)
    a = run_episode(env, actions, 7)
    b = run_episode(env, actions, 7)
    c = run_episode(env, actions, 8)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            if isinstance(u, np.ndarray):
                assert np.array_equal(u, v)
            else:
                assert u == v
    assert not all(np.array_equal(x[0], y[0]) for x, y in zip(a, c))


def test_observations_never_share_memory():
    env = gym.make("contour_gym/Circle-v1")
    o0, _ = env.reset(seed=0)
    o1 = env.step(env.action_space.sample())[0]
    o2 = env.step(env.action_space.sample())[0]
    assert not np.shares_memory(o0, o1) and not np.shares_memory(o1, o2)
    venv = gym.make_vec("contour_gym/Circle-v1", num_envs=2, vectorization_mode="vector_entry_point")
    v0, _ = venv.reset(seed=0)
    v1 = venv.step(venv.action_space.sample())[0]
    assert not np.shares_memory(v0, v1)


def _finite_tree(x):
    if isinstance(x, dict):
        return all(_finite_tree(v) for v in x.values())
    if isinstance(x, (list, tuple)):
        return all(_finite_tree(v) for v in x)
    if isinstance(x, (float, int, np.floating, np.integer)):
        return bool(np.isfinite(x))
    if isinstance(x, np.ndarray) and x.dtype.kind in "fiu":
        return bool(np.all(np.isfinite(x)))
    return True


@pytest.mark.parametrize("env_id", IDS)
def test_random_and_corner_actions_run_whole_episodes_finite(env_id):
    env = gym.make(env_id)
    n = env.action_space.shape[0]
    corners = [np.array(c, dtype=np.float32) for c in itertools.product((-1.0, 1.0), repeat=n)]
    rng = np.random.default_rng(1)
    plans = [lambda k, c=c: c for c in corners]  # every corner of the box
    plans.append(lambda k: rng.uniform(-1, 1, n).astype(np.float32))
    plans.append(lambda k: np.full(n, 5.0 * (-1) ** k, dtype=np.float32))  # beyond the box: clipped
    for seed, plan in enumerate(plans):
        obs, info = env.reset(seed=seed)
        assert _finite_tree(info)
        for k in range(info["episode_steps"] + 1):  # the episode ends by its announced length
            obs, r, term, trunc, info = env.step(plan(k))
            assert np.all(np.isfinite(obs)) and np.isfinite(r) and _finite_tree(info)
            assert env.observation_space.contains(obs)
            if term or trunc:
                assert "metrics" in info
                break
        assert term or trunc


def test_non_finite_action_raises():
    env = gym.make("contour_gym/Circle-v1").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0, np.nan, 0, 0, 0], dtype=np.float32))


@pytest.mark.parametrize("kwargs, field", [
    ({"radius": -1.0}, "radius"),
    ({"controller": "pid"}, "controller"),
    ({"cee": "magic"}, "cee"),
    ({"plant": "factory"}, "plant"),
    ({"decision_period": 0.00015}, "decision_period"),
    ({"decision_period": 0.0}, "decision_period"),
    ({"tuned_gains": ("gamma", "zeta")}, "tuned_gains"),
    ({"controller": "ismc", "tuned_gains": ("gamma",)}, "tuned_gains"),
    ({"feedrate": float("nan")}, "feedrate"),
    ({"contour": "square"}, "square"),
    ({"render_mode": "ascii"}, "render_mode"),
    ({"revolutions": 0}, "revolutions"),
])
def test_bad_arguments_raise_a_clear_value_error(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ContouringEnv(**kwargs)


def test_zero_action_is_the_paper_gains_and_full_actions_walk_to_the_box_ends_at_the_rate_limit():
    env = ContouringEnv()
    env.reset(seed=0)
    info = env.step(np.zeros(5, np.float32))[4]
    paper = {"gamma": 20.0, "a": 20.0, "b": 20.0, "kappa": 4.0, "mu": 0.125}
    assert info["gains"] == pytest.approx(paper, rel=1e-15)
    limit = env.unwrapped.task.reward_config.gain_rate_limit
    span = env.unwrapped.task.gain_map.span
    for sign in (1.0, -1.0):
        prev = np.log([info["gains"][g] for g in paper])
        for _ in range(int(np.ceil(2 * np.log(span) / limit)) + 1):
            info = env.step(sign * np.ones(5, np.float32))[4]
            now = np.log([info["gains"][g] for g in paper])
            assert np.all(np.abs(now - prev) <= limit * (1 + 1e-12))
            assert info["gain_change"] == pytest.approx(np.abs(now - prev).sum(), rel=1e-9, abs=1e-15)
            prev = now
        assert info["gains"] == pytest.approx({g: v * span ** sign for g, v in paper.items()}, rel=1e-12)


@pytest.mark.parametrize("env_id, plant", [("contour_gym/Circle-v1", "lab"), ("contour_gym/Astroid-v1", "ideal"),
                                           ("contour_gym/Astroid-v1", "lab")])
def test_reference_policy_gives_exactly_the_core_metrics(env_id, plant):
    env = gym.make(env_id, plant=plant)
    policy = contour_gym.ReferencePolicy.for_env(env)
    obs, info = env.reset(seed=3)
    done = False
    while not done:
        obs, r, term, trunc, step_info = env.step(policy.predict(obs, deterministic=True)[0])
        done = term or trunc
    task = env.unwrapped.task
    scenario = task.scenarios[0]
    core = Batch([StageSpec(scenario.contour, scenario.feed, scenario.plant, ControllerConfig(), info["noise_seed"])])
    core.run()
    want = core.metrics()[0]
    for key, value in step_info["metrics"].items():
        assert value == want[key], key
    assert step_info["metrics"]["contour_error_ave"] > 0


def test_divergence_terminates_cleanly_with_a_flag():
    env = ContouringEnv(controller=ControllerConfig(error_limit=1e-4), plant="lab")
    env.reset(seed=0)
    for _ in range(300):
        obs, r, term, trunc, info = env.step(np.ones(5, np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if term or trunc:
            break
    assert term and info["diverged"] and info["metrics"]["diverged"] == 1.0
    task = env.unwrapped.task
    steps_left = task.episode_steps(0) - int(task.steps[0]) + 1  # this step included
    assert r == task.reward_config.crash_charge(steps_left) == -task.reward_config.step_cost_max * (steps_left + 1)
    with pytest.raises(RuntimeError):
        env.step(np.zeros(5, np.float32))


@pytest.mark.parametrize("env_id", ["contour_gym/Circle-v1", "contour_gym/Randomized-v1", "contour_gym/PaperSuite-v1"])
def test_vector_env_equals_single_envs_across_autoreset(env_id):
    n, steps, seed = 3, 500, 11
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", revolutions=0.3)
    singles = [gym.make(env_id, revolutions=0.3) for _ in range(n)]
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, (steps, n, venv.single_action_space.shape[0])).astype(np.float32)
    vobs, _ = venv.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(vobs, np.stack(sobs))
    done = [False] * n
    resets = 0
    for t in range(steps):
        vobs, vr, vterm, vtrunc, vinfo = venv.step(actions[t])
        for i, e in enumerate(singles):
            if done[i]:  # next-step autoreset: the vector env resets this stage now
                o, _ = e.reset()
                r, term, trunc = 0.0, False, False
                done[i] = False
                resets += 1
            else:
                o, r, term, trunc, _ = e.step(actions[t, i])
                done[i] = term or trunc
            assert np.array_equal(vobs[i], o), (t, i)
            assert vr[i] == r and vterm[i] == term and vtrunc[i] == trunc
    assert resets >= n  # every stage went through at least one autoreset


def test_pickle_round_trip_and_async_vector_env():
    env = gym.make("contour_gym/Astroid-v1")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(5, np.float32))
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    a = env.unwrapped.step(np.full(5, 0.3, np.float32))
    b = clone.step(np.full(5, 0.3, np.float32))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    venv = gym.vector.AsyncVectorEnv([lambda: gym.make("contour_gym/Circle-v1") for _ in range(2)])
    try:
        obs, _ = venv.reset(seed=0)
        obs, r, term, trunc, _ = venv.step(np.zeros((2, 5), np.float32))
        assert obs.shape == (2, 26) and np.all(np.isfinite(r))
    finally:
        venv.close()


def test_rgb_array_render_and_record_video(tmp_path):
    env = gym.make("contour_gym/Circle-v1", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.zeros(5, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # something is drawn
    pytest.importorskip("moviepy")
    rec = gym.wrappers.RecordVideo(gym.make("contour_gym/Circle-v1", render_mode="rgb_array", revolutions=0.2),
                                   str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    rec.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = rec.step(np.zeros(5, np.float32))
        done = term or trunc
    rec.close()
    assert list(tmp_path.glob("*.mp4"))


def test_every_env_class_has_a_card():
    for cls in (ContouringEnv, ContouringVectorEnv):
        doc = cls.__doc__
        for section in ("## Description", "## Action Space", "## Observation Space", "## Rewards",
                        "## Starting State", "## Episode End", "## Arguments", "## Vectorized environment",
                        "## Version History"):
            assert section in doc, section
    assert "next-step mode" in ContouringVectorEnv.__doc__


def test_sb3_adapter_runs_and_resets_like_sb3_expects():
    from agents.sb3_vec_env import SB3VecEnv
    from stable_baselines3.common.vec_env import VecEnv

    venv = SB3VecEnv(ContouringVectorEnv(num_envs=2, revolutions=0.1))
    assert isinstance(venv, VecEnv)
    venv.seed(0)
    obs = venv.reset()
    ended = 0
    for _ in range(40):
        obs, r, done, infos = venv.step(np.zeros((2, 5), np.float32))
        assert obs.shape == (2, 26) and np.all(np.isfinite(obs))
        for i in np.flatnonzero(done):
            assert "terminal_observation" in infos[i] and "metrics" in infos[i]
            ended += 1
    assert ended >= 2


def test_human_render_mode_runs_headless(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")  # no display here: the window code runs on a non-interactive canvas
    env = ContouringEnv(render_mode="human", revolutions=0.05)
    env.reset(seed=0)
    for _ in range(3):
        assert env.step(np.zeros(5, np.float32))[0].shape == (26,)
    assert env.render() is None
    env.close()


def test_controller_fields_as_a_dict_set_what_the_zero_action_means():
    env = ContouringEnv(controller={"gamma": 10.0, "a": 40.0})
    env.reset(seed=0)
    info = env.step(np.zeros(5, np.float32))[4]
    assert info["gains"]["gamma"] == 10.0 and info["gains"]["a"] == 40.0 and info["gains"]["kappa"] == 4.0
    with pytest.raises(ValueError, match="controller"):
        ContouringEnv(controller={"gama": 10.0})


# ---------------------------------------------------------------- feasibility, default plant, Randomized draw
@pytest.mark.parametrize("env_id", IDS)
def test_reset_info_carries_the_feasibility(env_id):
    from contour_gym.sim.feasibility import feasibility

    env = gym.make(env_id)
    _, info = env.reset(seed=3)
    peak, ok = info["peak_feedforward_v"], info["feasible"]
    assert isinstance(peak, list) and len(peak) == 2 and all(isinstance(v, float) and v > 0 for v in peak)
    assert isinstance(ok, bool)
    s = env.unwrapped.task.scenarios[0]
    # Randomized and the scenario families screen their draws at 1 kHz
    stride = 10 if "Randomized" in env_id or env_id in FAMILY_ENV_IDS else 1
    assert peak == feasibility(s.contour, s.feed, s.plant, stride=stride)["peak_feedforward_v"]
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    _, vinfo = venv.reset(seed=3)
    assert vinfo["feasible"].dtype == bool and vinfo["feasible"].shape == (2,) and vinfo["_feasible"].all()
    assert list(vinfo["peak_feedforward_v"][0]) == peak


def test_default_plant_is_the_bench_preset():
    from contour_gym.sim.config import bench_plant

    for env_id in ("contour_gym/Contouring-v1", "contour_gym/Circle-v1", "contour_gym/PaperSuite-v1"):
        assert gym.make(env_id).reset(seed=0)[1]["plant"] == bench_plant().as_dict(), env_id
    assert ContouringEnv(plant="lab").reset(seed=0)[1]["plant"] == contour_gym.sim.config.lab_plant().as_dict()
    assert "bench" in ContouringEnv.__doc__ and "Randomized-v1 draws" in ContouringEnv.__doc__
    with pytest.raises(ValueError, match="plant"):
        ContouringEnv(suite="randomized", plant="nope")


def test_randomized_on_one_plant_keeps_it_and_still_draws_contours():
    from contour_gym.sim.config import bench_plant

    env = gym.make("contour_gym/Randomized-v1", plant="bench")
    infos = [env.reset(seed=s)[1] for s in range(12)]
    assert all(i["plant"] == bench_plant().as_dict() for i in infos)
    assert len({i["scenario"] for i in infos}) > 6 and all(i["feasible"] for i in infos)
    drawn = gym.make("contour_gym/Randomized-v1")  # no plant: a plant per draw, as before
    assert len({str(drawn.reset(seed=s)[1]["plant"]) for s in range(6)}) == 6


def test_randomized_never_hands_out_an_infeasible_scenario():
    from contour_gym.envs.suites import RandomizedDraw
    from contour_gym.sim.feasibility import feasibility

    draw = RandomizedDraw()
    tried = []
    once = draw.draw_once
    draw.draw_once = lambda rng: tried.append(once(rng)) or tried[-1]
    for seed in range(150):
        s = draw(np.random.default_rng(seed))
        assert s.feasibility["feasible"] and s.feasibility["peak_fraction"] <= 0.9
        assert s.feasibility == feasibility(s.contour, s.feed, s.plant, 0.9 * 0.999, stride=10)  # the 1 kHz screen
        assert feasibility(s.contour, s.feed, s.plant)["feasible"]  # and at 10 kHz, the kernel's rate
    assert len(tried) > 150  # some draws were infeasible and were redrawn
    env = gym.make("contour_gym/Randomized-v1")
    for seed in range(20):
        assert env.reset(seed=seed)[1]["feasible"] is True


def test_randomized_draw_is_reproducible_and_gives_up_with_a_clear_error():
    from contour_gym.sim.config import bench_plant
    from contour_gym.envs.suites import RandomizedDraw

    a = RandomizedDraw()(np.random.default_rng(9))
    b = RandomizedDraw()(np.random.default_rng(9))
    assert a == b and a.feasibility == b.feasibility
    with pytest.raises(RuntimeError, match="no feasible scenario in 5 tries"):
        RandomizedDraw(plant=bench_plant(u_max=1.0), max_redraws=5)(np.random.default_rng(0))
    fixed = RandomizedDraw(plant=bench_plant())(np.random.default_rng(1))
    assert fixed.plant == bench_plant() and fixed.feasibility["feasible"]


def test_random_bench_plant_is_centred_on_the_bench_within_the_documented_ranges():
    from contour_gym.sim.config import BENCH_EFFECTS, bench_plant, lab_plant
    from contour_gym.envs.suites import random_bench_plant

    bench = bench_plant()
    plants = [random_bench_plant(np.random.default_rng(s)) for s in range(300)]
    assert random_bench_plant(np.random.default_rng(4)) == plants[4]  # reproducible from the rng
    assert len({p.k for p in plants}) == 300

    def within(values, lo, hi):
        values = np.asarray(values, dtype=float)
        return bool(np.all(values >= lo - 1e-12) and np.all(values <= hi + 1e-12))

    for name, scale in (("k", 0.2), ("tau", 0.2), ("friction_pos", 0.3), ("friction_neg", 0.3)):
        centre = np.array(getattr(bench, name))
        drawn = np.array([getattr(p, name) for p in plants])
        assert within(drawn / centre, 1 - scale, 1 + scale), name
        assert np.allclose(drawn.mean(axis=0) / centre, 1.0, atol=0.05), name  # centred
        assert drawn.std(axis=0).min() > 0.05 * scale, name  # per axis, not one factor

    def check_effects(plants, centre):
        for name, (_, (lo, hi)) in BENCH_EFFECTS.items():
            c = np.atleast_1d(np.array(getattr(centre, name), dtype=float))
            drawn = np.array([np.atleast_1d(getattr(p, name)) for p in plants], dtype=float)
            if isinstance(getattr(centre, name), int):
                assert all(isinstance(getattr(p, name), int) for p in plants)
                want_lo = np.maximum(lo, c - 1)  # +-1 of the centre, from zero too
                want_hi = np.minimum(hi, c + 1)
                assert set(drawn.ravel()) == set(range(int(want_lo.min()), int(want_hi.max()) + 1)), name
            else:
                want_lo = np.where(c == 0, max(lo, 0.0), np.maximum(lo, 0.5 * c))
                want_hi = np.where(c == 0, 0.5 * hi, np.minimum(hi, 1.5 * c))
                assert within(drawn, want_lo, want_hi), name
                assert np.all(drawn.max(axis=0) - drawn.min(axis=0) > 0.8 * (want_hi - want_lo)), name
    check_effects(plants, bench)
    # the same rules around a centre whose effects are zero (the lab plant): a real effect
    # [0, half the range's top], an integer one [0, 1]
    lab = lab_plant()
    check_effects([random_bench_plant(np.random.default_rng(s), centre=lab) for s in range(200)], lab)
    # what the draw leaves alone is the bench's
    for field in ("u_max", "dac_bits", "encoder_counts_per_mm", "delay_samples", "velocity_filter_bandwidth"):
        assert all(getattr(p, field) == getattr(bench, field) for p in plants), field


# the names that had a v0 (Toolpath, RandomizedPrograms and RandomizedLoads began later)
V0_NAMES = ("Contouring", "Circle", "Astroid", "PaperSuite", "Randomized")


@pytest.mark.parametrize("env_id", [f"contour_gym/{n}-v1" for n in V0_NAMES])
def test_the_v0_ids_are_gone_with_a_pointer_to_v1(env_id):
    old = env_id.replace("-v1", "-v0")
    assert env_id in ENV_IDS and old not in gym.registry
    # Gymnasium names the newest version (v2 under MDP v2; Randomized's is v4)
    with pytest.raises(gym.error.DeprecatedEnv, match=r"-v[1234]` instead"):
        gym.make(old)


def test_toolpath_env_runs_a_program_given_as_text_and_the_held_out_programs_evaluate():
    from baselines.evaluation import run_suite
    from baselines.policies import make_policy
    from contour_gym.contours.feed import plan_feed
    from contour_gym import contours

    program = "G21 G90\nG0 X0 Y0\nG1 X15 F1200\nG1 Y10\n"
    env = gym.make("contour_gym/Toolpath-v0", gcode=program, plant="lab")
    _, info = env.reset(seed=0)
    profile = plan_feed(contours.from_gcode(program))
    assert info["scenario"] == "program pass 0" and info["feasible"]
    assert info["episode_steps"] == -(-profile.n_samples // 100)
    steps = 0
    while True:
        _, _, term, trunc, last = env.step(np.zeros(5, np.float32))
        steps += 1
        if term or trunc:
            break
    assert trunc and not term and steps == info["episode_steps"]
    # the programmed corner is in the drawing, the stage rounds it within 10 um of the corner point
    # (so 7 um of the legs, which eps* measures) plus its own error
    assert 0.006 < last["metrics"]["contour_error_max"] < 0.02
    venv = gym.make_vec("contour_gym/Toolpath-v0", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (2, env.observation_space.shape[0])
    rows, _ = run_suite(make_policy("reference"), "toolpath-test", "bench", [0])
    assert sorted(r["contour"] for r in rows) == ["gear", "slot pass 0", "slot pass 1"]
    assert all(not r["metrics"]["diverged"] for r in rows)


def test_randomized_v2_adds_the_training_programs_and_leaves_v1_draws_alone():
    from contour_gym.envs.suites import RandomizedDraw
    from contour_gym.envs.toolpaths import HELDOUT_PROGRAMS

    # a share of 0 takes no random number for it: the draws are v1's, scenario for scenario
    for seed in range(5):
        a = RandomizedDraw()(np.random.default_rng(seed))
        b = RandomizedDraw(toolpath_share=0.0)(np.random.default_rng(seed))
        assert a.name == b.name and a.plant == b.plant
    draw = RandomizedDraw(toolpath_share=0.2)
    rng = np.random.default_rng(0)
    names = [draw(rng).name for _ in range(200)]
    share = np.mean([n.startswith("toolpath ") for n in names])
    assert 0.12 < share < 0.28  # 0.2 +- 3 standard errors of 200 draws
    assert not any(h in n for n in names for h in HELDOUT_PROGRAMS)  # the held-out programs never train
    env = gym.make("contour_gym/Randomized-v2")
    seen = set()
    for seed in range(40):
        _, info = env.reset(seed=seed)
        assert info["feasible"]
        seen.add(info["scenario"].split()[0])
    assert "toolpath" in seen and len(seen) > 1
    with pytest.raises(ValueError, match="toolpath_share = 0.5 applies to the randomized suite only"):
        gym.make("contour_gym/Circle-v1", toolpath_share=0.5)
    with pytest.raises(ValueError, match=r"toolpath_share = 2 is outside the allowed range \[0, 1\]"):
        gym.make("contour_gym/Randomized-v1", toolpath_share=2)


@pytest.mark.parametrize("kwargs, message", [
    ({"suite": "randomized", "radius": -5}, "radius = -5 applies to a fixed contour"),
    ({"suite": "heldout", "feedrate": float("nan")}, "feedrate = nan applies to a fixed contour"),
    ({"suite": "paper", "contour": "astroid"}, "contour = 'astroid' applies to a fixed contour"),
    # a 10 mm circle at 1e-6 mm/s: 2 pi 10 / 1e-6 = 6.28e7 s
    ({"feedrate": 1e-6}, r"feedrate = 1e-06 makes a run of 6.28e\+07 s .* at most 360 s"),
    ({"contour": "astroid", "contour_kwargs": [1, 2]}, r"contour_kwargs = \[1, 2\] must be a dict"),
    ({"reward": "x"}, "reward = 'x' must be None, a RewardConfig or a dict"),
])
def test_env_arguments_that_would_be_ignored_or_absurd_are_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("contour_gym/Contouring-v1", **kwargs)


def test_actions_of_the_wrong_shape_or_type_are_refused_and_change_nothing():
    env = gym.make("contour_gym/Circle-v1").unwrapped
    env.reset(seed=0)
    for bad in (np.zeros(4), np.zeros((2, 5)), np.zeros((5, 1)), np.zeros(5) + 0.5j, np.array(["a"] * 5),
                np.zeros(5, dtype=bool)):
        with pytest.raises(ValueError, match="action of"):
            env.step(bad)
    assert env.task.steps[0] == 0
    env.step(np.zeros((1, 5)))  # one stage: (n,) or (1, n)
    venv = gym.make_vec("contour_gym/Circle-v1", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    task = venv.task
    S = task.batch.S.copy()
    for bad in (np.zeros(10), np.zeros((5, 2)), np.zeros((1, 2, 5)), np.zeros(5), np.zeros((2, 5)) * 1j):
        with pytest.raises(ValueError, match=r"action of .* (must have shape \(2, 5\)|must be real)"):
            venv.step(bad)
    np.testing.assert_array_equal(task.batch.S, S)
    venv.step(np.zeros((2, 5), np.float32))


def test_a_stage_that_diverges_in_the_start_ramp_does_not_report_zero_error():
    """The top corner of the gain box on the lab astroid with a 0.2 mm limit diverges in the
    first 10 ms, inside the 0.25 s ramp: the sample it diverges at counts in the run."""
    from contour_gym.sim.config import ControllerConfig

    env = gym.make("contour_gym/Contouring-v1", controller=ControllerConfig(error_limit=2e-4), plant="lab",
                   contour="astroid").unwrapped
    env.reset(seed=0)
    _, _, term, _, info = env.step(np.ones(5, np.float32))
    assert term and info["diverged"] and env.task.batch.S[0, K.S_M] * K.TAU_S < 0.25
    m = info["metrics"]
    assert m["diverged"] and m["contour_error_max"] > 2e-4 and m["contour_error_true_max"] > 0.0
    assert env.task.run_metrics(0)["samples"] >= 1


def _fused_and_separate_tasks(num_stages, kwargs):
    """Two tasks alike but for the step's path: the default (a batch of at most 4 stages steps in one
    call, kernels/env_step.step_stages) and the separate calls (before_step, the parallel loop with
    parked stages, after_step, observe), which a batch on the parallel kernel takes."""
    from contour_gym.envs.options import task_for_env

    tasks = [task_for_env(num_stages, False, dict(kwargs)) for _ in range(2)]
    tasks[1].batch.parallel = True
    assert tasks[0].batch.serial and not tasks[1].batch.serial
    for task in tasks:
        task.log_every = 3
        for i in range(num_stages):
            task.reset_stage(i, 10 + i)
    return tasks


@pytest.mark.parametrize("kwargs", [{"suite": "paper"}, {"suite": "randomized", "preset_gains": True},
                                    {"contour": "circle", "action_mode": "increment", "tuned_gains": ["gamma"]}])
def test_the_step_in_one_call_equals_the_separate_calls(kwargs):
    """Bit for bit, with stages left out (active), episode ends, logs and the info rows; the info
    row also equals its plain-Python twins window_info and gains_in_force."""
    from contour_gym.envs.gains import GAIN_NAMES
    from contour_gym.kernels.env_step import GAIN_INFO_KEYS, WINDOW_INFO_KEYS

    assert GAIN_INFO_KEYS == GAIN_NAMES
    fused, separate = _fused_and_separate_tasks(3, kwargs)
    rng = np.random.default_rng(4)
    for step in range(260):
        actions = rng.uniform(-1.2, 1.2, (3, fused.action_size))
        active = None if step % 3 else rng.random(3) < 0.6
        outs = [task.step(actions, active=active) for task in (fused, separate)]
        for x, y in zip(*outs):
            assert x.tobytes() == y.tobytes()
        for name in ("obs", "last_action", "steps", "_gain_change"):
            assert getattr(fused, name).tobytes() == getattr(separate, name).tobytes(), name
        for name in ("S", "A", "C", "rng"):
            assert getattr(fused.batch, name).tobytes() == getattr(separate.batch, name).tobytes(), name
        for i in range(3):
            info = fused.step_info(i)
            assert info.pop("gains") == fused.gains_in_force(i) == separate.step_info(i)["gains"]
            assert info == fused.window_info(i)
            assert tuple(info) == tuple(fused.window_info(i)) == WINDOW_INFO_KEYS
            if outs[0][1][i] or outs[0][2][i]:
                for task in (fused, separate):
                    task.reset_stage(i)
    for i in range(3):
        assert fused.trajectory(i).tobytes() == separate.trajectory(i).tobytes()
        assert len(fused.trajectory(i)) > 0


def test_a_non_finite_action_in_one_call_changes_nothing():
    fused, _ = _fused_and_separate_tasks(2, {"contour": "circle"})
    before = [a.copy() for a in (fused.obs, fused.last_action, fused.batch.S, fused.batch.C, fused.batch.A)]
    actions = np.zeros((2, fused.action_size))
    actions[1, 2] = np.nan
    with pytest.raises(ValueError, match="must be finite"):
        fused.step(actions)
    for a, b in zip(before, (fused.obs, fused.last_action, fused.batch.S, fused.batch.C, fused.batch.A)):
        assert a.tobytes() == b.tobytes()
    assert (fused.steps == 0).all()


def test_remembered_plant_rows_and_dicts_are_the_plants_own():
    """The reset's caches (batch.plant_row_cached, task.plant_dict) answer each plant object with its
    own pack() and as_dict(), a fresh dict each time, and a new plant with its own."""
    from contour_gym.envs.task import plant_dict
    from contour_gym.sim.batch import plant_row_cached
    from contour_gym.sim.config import plant_preset

    bench = plant_preset("bench")
    other = bench.replace(k=(bench.k[0] * 1.1, bench.k[1]), mode_frequency=(300.0, 0.0))
    for plant in (bench, other, bench, other):
        assert plant_row_cached(plant).tobytes() == plant.pack().tobytes()
        d = plant_dict(plant)
        assert d == plant.as_dict()
        d["k"] = None
        assert plant_dict(plant) == plant.as_dict()
