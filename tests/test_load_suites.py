"""Loads and stops where the envs and the evaluation meet them: Randomized-v3's draws, the
robustness suite, the stop_time option."""
import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import contour_gym  # noqa: F401 - registers the ids
from contour_gym.envs.options import build_task
from contour_gym.envs.suites import (ROBUSTNESS_AFTER_S, ROBUSTNESS_LOAD_TIME, ROBUSTNESS_VARIANTS, RandomizedDraw,
                                     heldout_cases, robustness_cases)
from contour_gym.sim.config import bench_plant
from contour_gym.sim.feasibility import feasibility, feedforward


def test_a_load_share_of_zero_leaves_the_draws_alone_and_a_share_loads_that_many():
    for seed in range(5):
        a = RandomizedDraw(toolpath_share=0.2)(np.random.default_rng(seed))
        b = RandomizedDraw(toolpath_share=0.2, load_share=0.0)(np.random.default_rng(seed))
        assert a.name == b.name and a.plant == b.plant
    draw = RandomizedDraw(toolpath_share=0.2, load_share=0.3)
    rng = np.random.default_rng(1)
    scenarios = [draw(rng) for _ in range(300)]
    kinds = [s.name.rpartition(" + ")[2] for s in scenarios if " + " in s.name]
    share = len(kinds) / len(scenarios)
    assert 0.22 < share < 0.38  # 0.3 +- 3 standard errors of 300 draws (redraws of loaded draws shift it)
    assert set(kinds) == {"load step", "intermittent load", "friction change"}
    for s in scenarios:  # the name says what the plant carries, and every draw is feasible with it
        loaded = s.plant.disturbance_level != (0.0, 0.0) or bool(s.plant.load_windows) or \
            s.plant.friction_change_factor != (1.0, 1.0)
        assert loaded == (" + " in s.name) and s.feasibility["feasible"]
    with pytest.raises(ValueError, match=r"load_share = 1.5 is outside the allowed range \[0, 1\]"):
        RandomizedDraw(load_share=1.5)


def test_the_feasibility_screen_counts_the_load():
    name, contour, feed = heldout_cases()[6]  # circle r=37.5 at pi rad/s: the largest feedforward
    plant = bench_plant()
    _, u_free = feedforward(contour, feed, plant)
    loaded = feasibility(contour, feed, plant.replace(disturbance_level=(-3.0, -3.0)))
    # the drive cancels a constant -3 V load: every sample needs 3 V more
    np.testing.assert_allclose(loaded["peak_feedforward_v"], np.abs(u_free + 3.0).max(axis=0), rtol=1e-12)
    assert max(loaded["peak_feedforward_v"]) > max(feasibility(contour, feed, plant)["peak_feedforward_v"]) + 2.5


def test_randomized_v3_passes_the_checkers_and_draws_loads():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("contour_gym/Randomized-v3")
    names = [env.reset(seed=s)[0] is not None and env.unwrapped.task.scenarios[0].name for s in range(30)]
    assert any(" + " in n for n in names) and not all(" + " in n for n in names)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    with pytest.raises(ValueError, match="load_share = 0.3 applies to the randomized suite only"):
        gym.make("contour_gym/Circle-v1", load_share=0.3)


def test_the_robustness_suite_runs_every_test_case_long_enough_under_each_load():
    cases = robustness_cases()
    tests = heldout_cases()
    assert len(cases) == len(tests) * len(ROBUSTNESS_VARIANTS)
    for i, (name, contour, feed) in enumerate(tests):
        for j, variant in enumerate(ROBUSTNESS_VARIANTS):
            r_name, r_contour, r_feed, changes = cases[len(ROBUSTNESS_VARIANTS) * i + j]
            assert r_name == f"{name} | {variant}" and np.array_equal(r_contour.packed(), contour.packed())
            assert r_feed.omega == feed.omega and r_feed.revolutions == math.ceil(r_feed.revolutions)
            need = ROBUSTNESS_LOAD_TIME + ROBUSTNESS_AFTER_S
            assert r_feed.duration >= need  # a second under the load at least
            fewer = dataclasses.replace(r_feed, revolutions=r_feed.revolutions - 1.0) if r_feed.revolutions > 1 else None
            assert fewer is None or fewer.duration < need  # and no pass more than that takes
    task = build_task(num_stages=len(cases), suite="robustness", plant="lab")
    by_name = {s.name: s for s in task.scenarios}
    assert by_name["spline | unloaded"].plant == by_name["spline | unloaded"].plant.replace()
    step = by_name["spline | load 1 V at 1 s"].plant
    assert step.disturbance_level == (1.0, 1.0) and step.disturbance_time == (1.0, 1.0) and step.k[1] != 41.8
    fric = by_name["spline | friction x1.5 from 1 s"].plant
    assert fric.friction_change_factor == (1.5, 1.5) and fric.friction_change_time == (1.0, 1.0)


def test_evaluate_robustness_reports_each_variant_against_unloaded():
    from baselines.evaluation import run_suite
    from baselines.policies import make_policy
    from baselines.robustness import robustness_table

    policy = make_policy("reference")
    rows, _ = run_suite(policy, "robustness", "bench", [0])
    table = {e["variant"]: e for e in robustness_table(rows)}
    assert set(table) == set(ROBUSTNESS_VARIANTS)
    assert table["unloaded"]["eps_max_ratio_worst"] == 1.0
    # the unloaded variant of a case the suite did not lengthen is the test suite's run, bit for bit
    test_rows = {r["contour"]: r["metrics"] for r in run_suite(policy, "test", "bench", [0])[0]}
    by_name = {r["contour"]: r["metrics"] for r in rows}
    assert by_name["circle r=7.5 pi | unloaded"] == test_rows["circle r=7.5 pi"]
    # and each load changes every case's run
    for case in test_rows:
        for variant in ROBUSTNESS_VARIANTS:
            if variant != "unloaded":
                assert by_name[f"{case} | {variant}"] != by_name[f"{case} | unloaded"], (case, variant)


def test_stop_time_ends_a_named_contour_run_with_a_stop_and_scores_it():
    env = gym.make("contour_gym/Circle-v1", stop_time=0.2, plant="lab")
    _, info = env.reset(seed=0)
    assert info["feed"]["stop_time"] == 0.2
    plain = gym.make("contour_gym/Circle-v1", plant="lab").reset(seed=0)[1]
    # the run grows by the deceleration's second half and the dwell at rest
    assert info["feed"]["duration"] == pytest.approx(plain["feed"]["duration"] + 0.1 + 0.25, abs=1e-12)
    while True:
        _, _, term, trunc, last = env.step(np.zeros(env.action_space.shape, np.float32))
        if term or trunc:
            break
    m = last["metrics"]
    assert set(m) >= {"stop_overshoot", "settle_time", "settled"} and m["stop_overshoot"] >= 0.0
    task = build_task(num_stages=3, suite="paper-cases", stop_time=0.1)
    assert all(s.feed.stop_time == 0.1 for s in task.scenarios)
    with pytest.raises(ValueError, match="stop_time = 0.1 applies to the constant-feed suites"):
        build_task(suite="toolpath", stop_time=0.1)
    with pytest.raises(ValueError, match=r"stop_time = -1 is outside the allowed range \[0, 100\]"):
        build_task(stop_time=-1)
