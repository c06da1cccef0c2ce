"""rliable's aggregates as the comparison uses them, against hand-computed cases."""
import numpy as np
import pytest

pytest.importorskip("rliable")

from baselines.statistics import error_profiles, interval_estimates, iqm, score_matrix  # noqa: E402


def _rows(policy, values, seeds=(0,)):
    """rows of one policy: values[case] per seed (a list per seed)."""
    return [{"policy": policy, "contour": case, "seed": s, "metrics": {"e": v[i]}}
            for case, v in values.items() for i, s in enumerate(seeds)]


def test_scores_are_normalised_per_case_by_the_reference_mean():
    rows = _rows("tuned", {"c1": [2.0, 4.0], "c2": [10.0, 10.0]}, seeds=(0, 1))
    rows += _rows("run_a", {"c1": [1.5, 1.5], "c2": [5.0, 15.0]}, seeds=(0, 1))
    rows += _rows("run_b", {"c1": [3.0, 6.0], "c2": [20.0, 20.0]}, seeds=(0, 1))
    scores, cases = score_matrix(rows, ["run_a", "run_b"], "e", "tuned")
    assert cases == ["c1", "c2"]
    # tuned's means: c1 3, c2 10; run_a means 1.5, 10; run_b 4.5, 20
    assert np.allclose(scores, [[0.5, 1.0], [1.5, 2.0]])
    alone, _ = score_matrix(rows, ["tuned"], "e", "tuned")  # a fixed policy: one run per evaluation seed
    assert np.allclose(alone, [[2 / 3, 1.0], [4 / 3, 1.0]])


def test_iqm_and_probability_of_improvement_match_hand_computation():
    a = np.array([[1, 2], [3, 4], [5, 6], [7, 8.0]]) / 8
    assert iqm(a * 8) == pytest.approx(4.5)  # the middle half of 1..8: (3 + 4 + 5 + 6) / 4
    ref = np.ones((3, 2)) + np.array([[0.01], [0.0], [-0.01]])
    est = interval_estimates({"ref": ref, "a": a}, "ref", reps=300)
    assert est["a"]["iqm"] == pytest.approx(4.5 / 8)
    # P(a < ref): case 1 all 12 pairs; case 2 9 pairs, a tie (1.0 vs 1.0) counts half, 1.0 < 1.01 counts
    assert est["a"]["p_improvement"] == pytest.approx((1.0 + 10.5 / 12) / 2)
    assert est["a"]["iqm_low"] <= est["a"]["iqm"] <= est["a"]["iqm_high"]
    assert 0.0 <= est["a"]["p_improvement_low"] <= est["a"]["p_improvement"] <= est["a"]["p_improvement_high"] <= 1
    assert "p_improvement" not in est["ref"] and est["ref"]["runs"] == 3
    # the interval holds only values a bootstrap of the runs can give
    assert 1 / 8 <= est["a"]["iqm_low"] and est["a"]["iqm_high"] <= 1.0


def test_error_profile_is_the_share_of_scores_below_tau():
    a = np.array([[1, 2], [3, 4], [5, 6], [7, 8.0]]) / 8
    prof = error_profiles({"a": a}, np.array([0.3, 0.5, 1.0]), reps=200)["a"]
    assert np.allclose(prof[0], [2 / 8, 3 / 8, 7 / 8])  # 0.125, 0.25 < 0.3; 0.375 < 0.5; all but 1.0 < 1.0
    low, high = prof[1]
    assert np.all(low <= prof[0] + 1e-12) and np.all(prof[0] <= high + 1e-12)
