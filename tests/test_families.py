"""The scenario families: deterministic feasible draws, frozen suites, engagement in machining
passes, the unknown plant's reach, and the suite names evaluate takes."""
import json
import os

import numpy as np
import pytest

from contour_gym.contours.engagement import toolpath_windows
from contour_gym.envs import families as F
from contour_gym.envs import family_suites as S
from contour_gym.sim.config import bench_plant
from contour_gym.sim.cutting import cutting_load_at


@pytest.mark.parametrize("name", list(F.FAMILIES))
def test_draw_is_deterministic_and_feasible(name):
    fam = F.family_draw(name)
    a = [fam(np.random.default_rng(7)), fam(np.random.default_rng(8))]
    b = [fam(np.random.default_rng(7)), fam(np.random.default_rng(8))]
    for x, y in zip(a, b):
        assert x.name == y.name and x.plant == y.plant and x.feed == y.feed
        assert x.feasibility["feasible"]
        assert x.feasibility["peak_fraction"] <= 0.9


@pytest.mark.parametrize("name", list(F.FAMILIES))
@pytest.mark.parametrize("split", ["validation", "test"])
def test_suite_json_equals_a_fresh_draw(name, split):
    path = S.suite_file(name, split)
    with open(path) as f:
        doc = json.load(f)
    assert doc["seed"] == S.SEEDS[name][split]
    # a JSON round trip of the fresh draw: floats print exactly, tuples become lists
    assert doc["records"] == json.loads(json.dumps(S.fresh_records(name, split)))
    assert len(doc["records"]) == S.SIZES[split]


def test_validation_and_test_seeds_differ():
    seeds = [s for f in S.SEEDS.values() for s in f.values()]
    assert len(set(seeds)) == len(seeds)


def test_machining_passes_change_engagement_within_the_pass():
    for override in F.OVERRIDES:
        for program, index, path, feed in F.machining_passes(override):
            windows = toolpath_windows(path, feed)
            assert windows, f"{program} pass {index} never engages"
            t = np.arange(0.0, feed.duration, 1e-3)
            on = np.zeros_like(t, dtype=bool)
            for a, b in windows:
                on |= (t >= a) & (t < b)
            # the tool is in the air at some time and in the cut at another, inside one pass
            assert on.any() and (~on).any(), f"{program} pass {index}"


def test_machining_case_has_a_cutting_load_while_engaged():
    record = S.suite_records("machining", "validation")[0]
    name, path, feed, changes = F.case_of_record(record)
    plant = bench_plant().replace(**changes)
    assert min(plant.cutting_level) > 0.0
    t = np.arange(0.0, feed.duration, 1e-3)
    on = np.zeros_like(t, dtype=bool)
    for a, b in plant.cutting_windows:
        on |= (t >= a) & (t < b)
    ones = np.ones_like(t)
    load = cutting_load_at(plant, t, ones, ones)  # a unit direction: the level where engaged, zero elsewhere
    assert np.all(np.abs(load[:, on]).sum(axis=0) > 0.0) and np.all(load[:, ~on] == 0.0)
    # the level is the model's for this plant: F tau / (m k)
    from contour_gym.sim.cutting import cutting_model
    model = cutting_model(record["cut"])
    assert plant.cutting_level[0] == pytest.approx(model.force * plant.tau[0] / (model.mass[0] * plant.k[0] * 1e-3))


def test_unknown_plant_covers_heavier_and_lighter_than_randomized():
    base = bench_plant()
    fam = F.family_draw("unknown-plant")
    rng = np.random.default_rng(3)
    taus = np.array([fam.draw_record(rng)["plant"]["tau"] for _ in range(40)]) / np.asarray(base.tau)
    assert taus.max() > 1.2 and taus.min() < 0.8  # Randomized's tau is x[0.8, 1.2] of the bench's


def test_family_ids_match_their_longest_runs():
    assert F.FAMILY_IDS == F.family_ids()
    for spec in F.FAMILY_IDS.values():
        assert spec["max_episode_steps"] * F.FAMILY_DECISION_PERIOD >= F.longest_run_s(spec["kwargs"]["suite"])


def test_env_runs_a_family_draw_and_refuses_a_plant():
    from contour_gym.envs.options import build_task

    task = build_task(num_stages=1, suite="machining")
    assert task is not None
    with pytest.raises(ValueError, match="plant"):
        build_task(num_stages=1, suite="disturbances", plant="bench")


def test_evaluate_accepts_the_new_suite_names():
    from baselines.evaluation import SUITE_PARTS
    from contour_gym.envs.options import EVALUATION_CASES

    for name in ["validation-2"] + [S.suite_name(f, s) for f in F.FAMILIES for s in S.SIZES]:
        assert name in SUITE_PARTS and name in EVALUATION_CASES
    cases = EVALUATION_CASES["disturbances-val"]()
    assert len(cases) == S.SIZES["validation"]
    assert os.path.basename(S.suite_file("machining", "test")) == "machining-test.json"


def test_the_family_ids_are_registered_frozen_on_mdp_v2_and_end_a_run_terminated():
    """Each family id: its kwargs fixed, MDP v2, a time limit above its longest run, so a run's
    end is a termination (the program finished), never a truncation."""
    import gymnasium as gym
    import numpy as np

    from contour_gym.envs import FAMILY_ENV_IDS

    assert set(FAMILY_ENV_IDS) == {"contour_gym/Machining-v0", "contour_gym/Disturbances-v0",
                                   "contour_gym/UnknownPlant-v0", "contour_gym/Disturbances-v1"}
    for env_id, spec in FAMILY_ENV_IDS.items():
        assert gym.spec(env_id).max_episode_steps == spec["max_episode_steps"]
        env = gym.make(env_id)
        assert env.unwrapped.task.mdp == "v2"
        env.reset(seed=11)
        steps = 0
        while True:
            _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
            steps += 1
            if term or trunc:
                break
        assert term and not trunc and not info["diverged"], env_id
        assert steps <= spec["max_episode_steps"]


def test_the_headroom_studys_run_cost_is_the_reward_s_cost_without_lag_and_moves():
    """family_headroom.run_cost against RewardConfig.terms on the same window figures (mm, V)."""
    import pytest

    from benchmarks.studies.family_headroom import run_cost
    from contour_gym.envs.reward import RewardConfig

    m = {"contour_error_ave_um": 3.0, "tracking_rms_um": 40.0, "chatter_v_per_sample": 0.3, "saturation_fraction": 0.01}
    terms = RewardConfig().terms({"window_contour_error_ave": 3e-3, "window_tracking_rms": 40e-3,
                                  "window_chatter": 0.3, "window_saturation_fraction": 0.01,
                                  "window_lag_rms": 0.0, "gain_change": 0.0})
    assert run_cost(m) == pytest.approx(sum(terms.values()), rel=1e-12)


def test_the_vector_env_keeps_an_ids_time_limit():
    """gym.make_vec passes an id's max_episode_steps to the native vector env, which truncates a
    stage there as TimeLimit truncates the single env."""
    import gymnasium as gym
    import numpy as np

    venv = gym.make_vec("contour_gym/Machining-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert venv.unwrapped.max_episode_steps == gym.spec("contour_gym/Machining-v0").max_episode_steps
    from contour_gym.envs import ContouringVectorEnv

    short = ContouringVectorEnv(num_envs=2, max_episode_steps=3, suite="machining", mdp="v2")
    short.reset(seed=0)
    for k in range(3):
        _, _, term, trunc, _ = short.step(np.zeros((2, 5), np.float32))
        assert not term.any()
        assert trunc.all() == (k == 2)
    _, reward, term, trunc, _ = short.step(np.zeros((2, 5), np.float32))  # the autoreset step
    assert not (term | trunc).any() and (reward == 0).all()


def test_the_tuner_draws_a_familys_training_scenarios_and_records_the_family():
    import pytest

    from baselines.tune import objective_record, training_scenarios
    from contour_gym.envs.families import case_of_record, draw_records

    scenarios = training_scenarios(3, seed=5, family="machining")
    # the family's own draw from the same seed: the same cases, in order, each feasible
    assert [s.name for s in scenarios] == [case_of_record(r)[0] for r in draw_records("machining", 5, 3)]
    assert all(s.feasibility["feasible"] for s in scenarios)
    assert objective_record("bench", 16, "machining")["family"] == "machining"
    assert "family" not in objective_record("bench", 16)  # the studies recorded before families keep their record
    with pytest.raises(ValueError, match="plant = 'lab'.*allowed plant is 'bench'"):
        training_scenarios(2, plant="lab", family="machining")
    with pytest.raises(ValueError, match="family = 'milling' is not one of"):
        training_scenarios(2, family="milling")


def test_disturbances_v0_records_have_no_override_and_equal_their_frozen_json():
    """Disturbances-v0 is kept bit for bit: its draw gives rate feeds and no override field, and
    its frozen suites are a fresh draw of its own (unchanged) family."""
    from contour_gym.sim.config import FeedConfig

    for split in S.SIZES:
        with open(S.suite_file("disturbances", split)) as f:
            doc = json.load(f)
        assert doc["family"] == "disturbances"
        assert doc["records"] == json.loads(json.dumps(F.draw_records("disturbances", doc["seed"], S.SIZES[split],
                                                                      F.DisturbanceFamily())))
        assert all("override_changes" not in r for r in doc["records"])
        assert all(type(F.case_of_record(r)[2]) is FeedConfig for r in doc["records"])


def test_disturbances_v1_draws_override_changes_on_the_knob_within_the_run():
    """Over training draws: about half with override changes (1/2 + 1/64 before the screen), each
    a knob setting other than the one in force, after the start ramp or the previous change's end
    and before the passes end; the name says so; a seed repeats its draw."""
    from contour_gym.contours.feed_override import OverrideProfile

    records = F.draw_records("disturbances-v1", 5, 120)
    assert records == F.draw_records("disturbances-v1", 5, 120)
    with_override = [r for r in records if r["override_changes"]]
    assert 0.3 < len(with_override) / len(records) < 0.7
    assert {len(r["override_changes"]) for r in with_override} == {1, 2}
    for r in with_override:
        feed = F.case_of_record(r)[2]
        assert isinstance(feed, OverrideProfile) and "override" in r["name"]
        setting, free = 1.0, feed.ramp_time
        for (t, ratio), (start, end, r_k) in zip(r["override_changes"], feed.changes):
            assert ratio in F.OVERRIDE_KNOB and ratio != setting and (t, ratio) == (start, r_k)
            assert free <= start < end < feed.duration
            setting, free = ratio, end
    assert all(not r["override_changes"] and "override" not in r["name"] for r in records if r not in with_override)


def test_an_override_change_shows_in_the_envs_reference_speed():
    """On a circle (|r'| = R) the observed feedrate is the sigma rate: before a change F, after it
    F x the knob's setting, whatever the observation's scale."""
    import gymnasium as gym

    env = gym.make("contour_gym/Disturbances-v1")
    for seed in range(200):
        env.reset(seed=seed)
        s = env.unwrapped.task.scenarios[0]
        if s.contour.name == "circle" and getattr(s.feed, "changes", ()):
            break
    else:
        pytest.fail("no circle with an override change in 200 resets")
    start, end, ratio = s.feed.changes[0]
    next_start = s.feed.changes[1][0] if len(s.feed.changes) > 1 else s.feed.duration
    i = env.unwrapped.task.obs_names.index("feedrate")
    dt = F.FAMILY_DECISION_PERIOD
    seen = {}
    k = 0
    while True:
        obs, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        k += 1
        seen[k * dt] = float(obs[i])
        if term or trunc:
            break
    before = [v for t, v in seen.items() if s.feed.ramp_time + dt < t < start - dt]
    after = [v for t, v in seen.items() if end + dt < t < next_start - dt]
    assert before and after
    assert np.ptp(before) <= 1e-6 * max(before) and np.ptp(after) <= 1e-6 * max(after)
    assert np.mean(after) / np.mean(before) == pytest.approx(ratio, rel=1e-5)


def test_the_headroom_class_is_one_from_an_override_change_on():
    """Disturbances-v1's class: the loads' class (the same plant without the override) or any
    decision from the one the first override change starts in on."""
    import dataclasses

    from benchmarks.studies.family_headroom import DECISION_S, classes

    changed = 0
    for record in S.suite_records("disturbances-v1", "validation"):
        name, contour, feed, changes = F.case_of_record(record)
        n = int(np.ceil(feed.duration / DECISION_S))
        on = classes("disturbances-v1", (name, contour, feed, changes), n)
        loads_only = classes("disturbances-v1", (name, contour, dataclasses.replace(feed, changes=()), changes), n)
        expected = loads_only.copy()
        if feed.changes:
            changed += 1
            first = int(feed.changes[0][0] // DECISION_S)  # the decision the change starts in
            expected[first:] = True
        assert np.array_equal(on, expected), name
    assert changed > 0
