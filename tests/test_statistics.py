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


def _comparison_module():
    """baselines.comparison (its command line: benchmarks/studies/agents_vs_baselines.py)."""
    import baselines.comparison

    return baselines.comparison


def _metrics(e, chatter=0.2, sat=0.0):
    keys = ("contour_error_max_um", "contour_error_true_ave_um", "contour_error_true_max_um", "tracking_rms_um",
            "tracking_rms_true_um", "u_peak_v", "gain_rate", "cost_per_step")
    return dict({k: 1.0 for k in keys}, contour_error_ave_um=e, chatter_v_per_sample=chatter, saturation_fraction=sat,
                diverged=0.0)


def test_comparison_table_claims_better_only_with_the_interval_below_one_and_smoothness_kept(tmp_path):
    import json

    cmp = _comparison_module()
    runs = {}
    for config in ("calm", "loud"):
        runs[config] = []
        for seed in range(5):
            d = tmp_path / f"{config}_s{seed}"
            d.mkdir()
            (d / "config.json").write_text(json.dumps({"algo": "sac", "env_kwargs": {"controller": {}}}))
            (d / "status.json").write_text(json.dumps({"train_minutes": 2.0, "num_timesteps": 10}))
            (d / "best_model.zip").write_text("")
            runs[config].append(str(d))
    assert cmp.find_runs(str(tmp_path)) == runs
    rows = []
    cases = ("c1", "c2", "c3")
    for seed in range(3):
        for i, c in enumerate(cases):
            base = 1.0 + i
            rows.append({"policy": "tuned:T", "contour": c, "seed": seed, "metrics": _metrics(base * (1 + 0.01 * seed))})
            for f in cmp.FIXED:
                rows.append({"policy": f, "contour": c, "seed": seed, "metrics": _metrics(3 * base)})
            for k, d in enumerate(runs["calm"]):
                rows.append({"policy": f"agent:{d}", "contour": c, "seed": seed,
                             "metrics": _metrics(base * (0.7 + 0.02 * k), chatter=0.1)})
            for k, d in enumerate(runs["loud"]):
                rows.append({"policy": f"agent:{d}", "contour": c, "seed": seed,
                             "metrics": _metrics(base * (0.6 + 0.02 * k), chatter=0.5)})
    table, scores = cmp.build_table(rows, runs, {"path": "T", "trials": 7}, reps=300, suite="test")
    by = {t["policy"]: t for t in table}
    assert scores["calm"].shape == (5, 3) and scores["tuned"].shape == (3, 3)
    assert by["calm"]["iqm"] == pytest.approx(np.mean([0.7 + 0.02 * k for k in range(5)]) / 1.01, rel=1e-9)
    assert by["calm"]["iqm_high"] < 1.0 and by["calm"]["better_than_tuned"]
    # less error, but more chatter than the tuned gains: not a claim of better
    assert by["loud"]["iqm_high"] < 1.0 and not by["loud"]["smoothness_no_worse_than_tuned"]
    assert not by["loud"]["better_than_tuned"]
    assert by["calm"]["p_improvement"] == pytest.approx(1.0)
    assert by["calm"]["train_minutes"] == 10.0 and by["calm"]["tuner_trials"] == 7
    assert not by["reference"]["better_than_tuned"]
    text = cmp.markdown(table, "test", 3)
    assert "| calm | 5 |" in text and "7 tuner trials, 10 min training" in text


def test_comparison_table_takes_other_fixed_gains_as_rows_and_checks_their_files(tmp_path):
    import argparse
    import json

    cmp = _comparison_module()
    rows = []
    for seed in range(3):
        for i, c in enumerate(("c1", "c2")):
            rows.append({"policy": "tuned:T", "contour": c, "seed": seed, "metrics": _metrics(1.0 + i)})
            rows.append({"policy": "tuned:C", "contour": c, "seed": seed, "metrics": _metrics(0.5 * (1.0 + i))})
            for f in cmp.FIXED:
                rows.append({"policy": f, "contour": c, "seed": seed, "metrics": _metrics(3.0)})
    table, scores = cmp.build_table(rows, {}, {"path": "T", "trials": 7}, reps=200, suite="validation",
                                    fixed_files={"centre": "C"})
    by = {t["policy"]: t for t in table}
    assert by["centre"]["iqm"] == pytest.approx(0.5) and scores["centre"].shape == (3, 2)
    assert by["centre"]["better_than_tuned"] and by["centre"]["tuner_trials"] == 0
    gains = tmp_path / "g.json"
    gains.write_text(json.dumps({"gains": {"gamma": 1, "a": 2, "b": 3, "kappa": 1, "mu": 0.1}}))
    parser = argparse.ArgumentParser()
    assert cmp.parse_fixed(parser, [f"centre={gains}"], {"tuned"}) == {"centre": str(gains)}
    for bad in (f"tuned={gains}", "centre", f"Centre={gains}", f"centre={tmp_path / 'missing.json'}"):
        with pytest.raises(SystemExit):
            cmp.parse_fixed(parser, [bad], {"tuned"})


def test_comparison_refuses_a_results_folder_that_holds_the_suites_table(tmp_path, capsys):
    import pytest

    cmp = _comparison_module()
    results = tmp_path / "results"
    results.mkdir()
    (results / "comparison_test.json").write_text("kept")
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        cmp.main(["--runs", str(tmp_path), "--tuned", str(tmp_path / "none.json"), "--out", str(out),
                  "--suite", "test", "--results", str(results)])
    assert exc.value.code == 2
    assert "already holds a test comparison" in capsys.readouterr().err
    assert (results / "comparison_test.json").read_text() == "kept" and not out.exists()
