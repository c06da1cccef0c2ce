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


def test_the_margin_floor_drops_a_setting_whose_linearised_loop_is_unstable():
    """gain_grid.below_floor against sim.margins directly: the tuned gains with a, b x4 have a
    linearised axis loop with a closed-loop pole outside the unit circle (negative margins) and are
    dropped at any floor at or above 0 dB / 0 deg; the tuned gains (every loop stable, margins
    above the default floor) are kept; a floor of -inf keeps both."""
    import math

    import pytest

    from baselines.policies import load_tuned_gains
    from benchmarks.studies.family_headroom import TUNED
    from benchmarks.studies.helpers.gain_grid import (MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, below_floor, check_floor,
                                              setting_margins)
    from contour_gym.sim.config import ControllerConfig, bench_plant
    from contour_gym.sim.margins import axis_margins, closed_loop_radius, axis_loop

    tuned = load_tuned_gains(TUNED)
    table = {"tuned": tuned, "stiff": dict(tuned, a=4 * tuned["a"], b=4 * tuned["b"])}
    plant = bench_plant()
    # the truth independent of the margin search: the closed loops' pole radii
    radius = {n: max(closed_loop_radius(axis_loop(ControllerConfig(**s), plant, ax, lp))
                     for ax in ("x", "y") for lp in ("normal", "tangent")) for n, s in table.items()}
    assert radius["stiff"] > 1.0 > radius["tuned"]
    margins = setting_margins(table, plant)
    for n, s in table.items():
        loops = [m for per in axis_margins(ControllerConfig(**s), plant).values() for m in per.values()]
        assert margins[n]["gain_margin_db"] == min(m["gain_margin_db"] for m in loops)
    assert margins["stiff"]["gain_margin_db"] < 0.0 and margins["stiff"]["phase_margin_deg"] < 0.0
    assert below_floor(margins, 0.0, 0.0) == ["stiff"]
    assert below_floor(margins, MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG) == ["stiff"]
    assert below_floor(margins, -math.inf, -math.inf) == []
    # a floor above the tuned gains' own margins drops them too, by either margin alone
    assert "tuned" in below_floor(margins, margins["tuned"]["gain_margin_db"] + 0.1, -math.inf)
    assert "tuned" in below_floor(margins, -math.inf, margins["tuned"]["phase_margin_deg"] + 0.1)
    with pytest.raises(ValueError, match="min_gain_margin_db"):
        check_floor(100.0, 0.0)
    with pytest.raises(ValueError, match="min_phase_margin_deg"):
        check_floor(0.0, 120.0)


def test_the_rich_grid_scales_each_gain_separately_and_jointly():
    import itertools

    from benchmarks.studies.helpers.gain_grid import GAINS, rich_grid

    base = {"gamma": 2.0, "a": 100.0, "b": 50.0, "kappa": 0.5, "mu": 0.02}
    grid = rich_grid(base, (0.5, 1.0, 3.0))
    assert len(grid) == 3 ** 5 and grid["x1"] == base
    assert grid["a x3 kappa x0.5"] == dict(base, a=300.0, kappa=0.25)
    # every product of the factors is there once (brute force over the named points)
    seen = {tuple(round(grid_s[g] / base[g], 12) for g in GAINS) for grid_s in grid.values()}
    assert seen == set(itertools.product((0.5, 1.0, 3.0), repeat=5))


def test_the_headroom_runs_class_errors_add_up_to_the_runs_error_and_the_floor_binds_the_circle_rules():
    """run_pairs' per-class eps*_ave, weighted by the class samples, is the run's eps*_ave (the
    kernel's own accumulator); the class-1 samples are those of the load window past the ramp
    (10 kHz); switch_circle's '+ margins' rule admits no setting below the floor."""
    import pytest

    from benchmarks.studies import family_headroom as fh
    from benchmarks.studies.helpers.gain_grid import below_floor, setting_margins
    from benchmarks.studies.switch_circle import T_OFF, T_ON, candidates, circle_case
    from contour_gym.kernels import layout as K
    from contour_gym.sim.config import bench_plant

    table = fh.settings(wide=True)
    names = ["tuned", "tuned ab x4", "soft"]
    case = circle_case()
    runs = fh.run_pairs("machining", [case], [(n, n) for n in names] + [("tuned", "tuned ab x4")], table)[0]
    for m in runs:
        (e0, e1), (n0, n1) = m["class_eps_ave_um"], m["class_samples"]
        assert (e0 * n0 + e1 * n1) / (n0 + n1) == pytest.approx(m["contour_error_ave_um"], rel=1e-9)
        assert n1 == round((T_OFF - T_ON) / K.TAU_S)
    margins = setting_margins({n: table[n] for n in names}, bench_plant())
    for m in runs[:3]:
        m["oscillation_v"] = 0.0
    ok = candidates(names, runs[:3], margins, "+ line + margins", 0.15, (3.0, 15.0))
    assert ok and not set(ok) & set(below_floor(margins, 3.0, 15.0))
    assert set(below_floor(margins, 3.0, 15.0)) == {"tuned ab x4", "soft"}


def test_the_class_lines_read_a_sine_only_in_the_class_that_carries_it():
    """family_headroom.class_lines on a synthetic log: a 200 Hz sine of 0.3 V on the x command in
    class 0's stretch only reads 0.3 V there (to the spectrum's 1 %) and nothing in class 1's."""
    import numpy as np
    import pytest

    from benchmarks.studies.family_headroom import CHUNK, class_lines
    from contour_gym.kernels import layout as K
    from contour_gym.sim.config import FeedConfig

    feed = FeedConfig(ramp_time=0.25)
    n = int(round(2.0 / K.TAU_S))
    t = np.arange(n) * K.TAU_S
    decision = (np.arange(-(-n // CHUNK)) * CHUNK * K.TAU_S >= 1.0).astype(int)
    log = np.zeros((n, K.NL))
    log[:, K.LOG_T] = t
    log[:, K.LOG_U1] = np.where(t < 1.0, 0.3 * np.sin(2 * np.pi * 200.0 * t), 0.0) + 0.5 * t  # a ramp: no line
    air, cut = class_lines(log, feed, decision)
    assert air == pytest.approx(0.3, rel=0.02)
    assert cut < 1e-9


def test_the_shortlisted_schedule_pairs_and_the_split_bound_by_hand():
    """schedule_pairs and split_bound on made-up constant runs (um): the shortlist takes the best
    per class among the settings each class admits, and the split bound is the sample-weighted
    mean of the classes' best errors, worked out by hand."""
    import pytest

    from benchmarks.studies.family_headroom import schedule_pairs, split_bound

    def run(air, cut, sat=0.0):
        return {"class_eps_ave_um": [air, cut], "class_samples": [300, 100], "contour_error_ave_um": 0.75 * air + 0.25 * cut,
                "diverged": False, "saturation_fraction": sat}
    names = ["p", "q", "r", "s"]
    runs = [run(1.0, 4.0), run(2.0, 1.0), run(0.5, 9.0), run(0.1, 0.1, sat=0.5)]  # s saturates: no candidate
    assert schedule_pairs(names, runs, set(), 1) == [("r", "q")]
    assert schedule_pairs(names, runs, ({"r"}, set()), 2) == [("p", "q"), ("p", "p"), ("q", "q"), ("q", "p")]
    assert len(schedule_pairs(names, runs, {"s"}, 0)) == 9  # every ordered pair of p, q, r
    assert split_bound(names, runs, set(), set()) == pytest.approx((0.5 * 300 + 1.0 * 100) / 400)
    assert split_bound(names, runs, {"r"}, {"q"}) == pytest.approx((1.0 * 300 + 4.0 * 100) / 400)


def test_the_heavy_machining_variant_draws_its_own_cut_ranges():
    import numpy as np
    import pytest

    from benchmarks.studies.helpers.machining_variants import VARIANTS, VariantMachining
    from contour_gym.envs.families import draw_records

    ranges = VARIANTS["heavy"]
    records = draw_records("machining", 11, 4, family=VariantMachining("heavy"))
    assert records == draw_records("machining", 11, 4, family=VariantMachining("heavy"))
    for r in records:
        for k in ("a_p", "a_e", "f_z"):
            assert ranges[k][0] <= r["cut"][k] <= ranges[k][1], (k, r["cut"])
    # heavier than the family's own draw from the same seed (its a_e is at most 1.5 mm)
    assert np.mean([r["cut"]["a_e"] for r in records]) > max(r["cut"]["a_e"] for r in draw_records("machining", 11, 4))
    with pytest.raises(ValueError, match="variant"):
        VariantMachining("feather")


def test_the_headroom_study_runs_the_test_suites_when_asked_and_refuses_a_variant_with_them(tmp_path, monkeypatch):
    import pytest

    from benchmarks.studies import family_headroom as fh
    from contour_gym.envs.family_suites import suite_cases

    class Seen(Exception):
        pass

    def capture(family, table, *args, cases=None, train=None):
        raise Seen(family, cases)

    monkeypatch.setattr(fh, "family_study", capture)
    with pytest.raises(Seen) as seen:
        fh.main(["--out", str(tmp_path / "t"), "--families", "machining", "--suite", "test"])
    assert seen.value.args[0] == "machining"
    assert [c[0] for c in seen.value.args[1]] == [c[0] for c in suite_cases("machining", "test")]
    assert len(seen.value.args[1]) == 16
    with pytest.raises(SystemExit):
        fh.main(["--out", str(tmp_path / "v"), "--families", "machining", "--suite", "test", "--variant", "heavy"])
    assert not (tmp_path / "v").exists()
