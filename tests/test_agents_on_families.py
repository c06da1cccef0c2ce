"""Round 10's study helpers on synthetic rows whose answers are known by hand."""
import pytest

from benchmarks.studies import agents_on_families as aof


def _row(policy, case, seed, eps, **extra):
    return {"policy": policy, "contour": case, "seed": seed,
            "metrics": dict({"contour_error_ave_um": eps, "contour_error_max_um": 2 * eps, "saturation_fraction": 0.0,
                             "oscillation_v": 0.05, "diverged": False}, **extra)}


def _rows():
    rows = []
    for case, ref in (("c1", 1.0), ("c2", 2.0), ("c3", 4.0)):
        for seed in (0, 1):
            rows.append(_row(aof.TUNED, case, seed, ref))
            rows.append(_row("agent:r/x_s1", case, seed, 0.5 * ref))  # half the tuned gains' error everywhere
            rows.append(_row("agent:r/x_s2", case, seed, 0.5 * ref))
            rows.append(_row("frozen:r/x_s1", case, seed, 0.6 * ref))
            rows.append(_row("frozen:r/x_s2", case, seed, 0.6 * ref))
        rows.append(_row("best per-run preset", case, 0, 0.8 * ref))  # an oracle runs one noise seed
    return rows


def test_scores_against_each_reference_are_the_ratios_built_in():
    groups = {aof.TUNED: [aof.TUNED], "best per-run preset": ["best per-run preset"],
              "x": ["agent:r/x_s1", "agent:r/x_s2"], "x" + aof.FROZEN: ["frozen:r/x_s1", "frozen:r/x_s2"]}
    table = aof.group_table(_rows(), groups, [aof.TUNED, "best per-run preset", "x"], reps=200)
    assert table["x"]["against"][aof.TUNED]["iqm"] == pytest.approx(0.5)
    assert table["x"]["against"]["best per-run preset"]["iqm"] == pytest.approx(0.5 / 0.8)
    assert table["x" + aof.FROZEN]["against"]["x"]["iqm"] == pytest.approx(1.2)
    assert table["best per-run preset"]["against"][aof.TUNED]["iqm"] == pytest.approx(0.8)
    assert table["best per-run preset"]["runs"] == 1 and table["x"]["runs"] == 2


def test_a_run_is_eligible_only_quiet_unsaturated_and_whole():
    ok = [_row("a", "c", 0, 1.0)["metrics"]]
    assert aof.eligible(ok)["eligible"]
    assert aof.eligible(ok + [dict(ok[0], diverged=True)])["why_not"] == ["diverged"]
    assert not aof.eligible(ok + [dict(ok[0], saturation_fraction=0.02)])["eligible"]
    assert not aof.eligible(ok + [dict(ok[0], oscillation_v=0.2)])["eligible"]
    assert aof.eligible(ok + [dict(ok[0], oscillation_v=aof.MAX_LINE_V)])["eligible"]  # at the limit: allowed


def _run(config, score, ok=True, minutes=1.0):
    return {"config": config, "score": score, "eligible": ok, "why_not": [] if ok else ["diverged"],
            "training_minutes": minutes}


def test_the_rule_takes_the_lowest_median_and_a_near_tie_goes_to_the_cheaper():
    runs = {f"a_s{i}": _run("a", s) for i, s in enumerate((0.90, 0.95, 0.99, 1.20))}
    runs.update({f"b_s{i}": _run("b", s, minutes=10.0) for i, s in enumerate((0.96, 0.97, 0.975))})
    sel = aof.select(runs)
    assert sel["medians"] == pytest.approx({"a": 0.97, "b": 0.97})
    assert sel["chosen"] == "a" and sel["best_run"] == "a_s0"  # tied within 1 %: a trained in less time
    runs["b_s0"] = _run("b", 0.5, minutes=10.0)
    runs["b_s1"] = _run("b", 0.5, minutes=10.0)
    assert aof.select(runs)["chosen"] == "b"


def test_the_rule_chooses_no_configuration_with_fewer_than_three_eligible_runs():
    runs = {"a_s1": _run("a", 0.5), "a_s2": _run("a", 0.5), "a_s3": _run("a", 0.1, ok=False),
            "b_s1": _run("b", 0.9), "b_s2": _run("b", 0.9), "b_s3": _run("b", 0.9)}
    assert aof.select(runs)["chosen"] == "b"
    runs["b_s3"] = _run("b", 0.9, ok=False)
    assert aof.select(runs)["chosen"] is None
