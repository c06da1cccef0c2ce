"""The leaderboard's scoring against hand-worked numbers, and the random policy's contract."""
import numpy as np
import pytest

from baselines.leaderboard import TUNED, family_table, runs_by_cases
from contour_gym.envs.policies import RandomPolicy


def _row(policy, case, seed, eps):
    return {"policy": policy, "contour": case, "seed": seed,
            "metrics": {"contour_error_ave_um": eps, "contour_error_max_um": 10 * eps, "saturation_fraction": 0.0}}


def test_each_policy_is_scored_on_its_own_seeds_against_the_tuned_gains_mean():
    rows = [_row(TUNED, c, s, e) for c, es in (("a", (1.0, 1.2, 1.4)), ("b", (2.0, 2.0, 2.0))) for s, e in enumerate(es)]
    rows += [_row("oracle", "a", 0, 0.6), _row("oracle", "b", 0, 1.0)]
    scores = runs_by_cases(rows, "oracle", ["a", "b"])
    np.testing.assert_allclose(scores, [[0.6 / 1.2, 1.0 / 2.0]])  # one run: the oracle's one seed
    assert runs_by_cases(rows, TUNED, ["a", "b"]).shape == (3, 2)
    with pytest.raises(ValueError, match="no run of case 'b'"):
        runs_by_cases(rows[:-1], "oracle", ["a", "b"])
    table = family_table(rows, {"oracle": "hindsight"}, reps=200)
    assert [e["policy"] for e in table] == ["oracle", TUNED]  # lowest IQM first
    assert table[0]["iqm"] == pytest.approx(0.5) and table[0]["budget"] == "hindsight"


def test_the_random_policy_is_uniform_in_the_box_and_reproducible():
    a = RandomPolicy(5, seed=3).predict(np.zeros(48))[0]
    b = RandomPolicy(5, seed=3).predict(np.zeros(48))[0]
    np.testing.assert_array_equal(a, b)
    batch = RandomPolicy(5, seed=3).predict(np.zeros((1000, 48)))[0]
    assert batch.shape == (1000, 5) and batch.dtype == np.float32
    assert batch.min() >= -1.0 and batch.max() <= 1.0 and abs(batch.mean()) < 0.05
