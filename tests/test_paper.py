"""The paper's directions in both presets (Section V), measured on the simulated experiments."""
import math

import numpy as np
import pytest

from contour_gym.paper import experiments as ps


@pytest.fixture(scope="module", params=["ideal", "lab"])
def fig13_rows(request):
    rows, _ = ps.fig13(request.param)
    return rows


def test_mf_has_lower_average_contour_error_than_vg_and_ismc_on_every_circle(fig13_rows):
    assert len(fig13_rows) == 12  # R_pi K = 1..8 and R_2pi K = 1..4
    for row in fig13_rows:
        mf = row["mf"]["contour_error_ave_um"]
        assert mf < row["vg"]["contour_error_ave_um"], row
        assert mf < row["ismc"]["contour_error_ave_um"], row
        assert not (row["mf"]["diverged"] or row["vg"]["diverged"] or row["ismc"]["diverged"])


def test_vg_against_plain_ismc_is_reported_as_measured(fig13_rows):
    # no direction is claimed here: the reduction is computed and must be a finite number
    for set_name in ("R_pi", "R_2pi"):
        red = ps.fig13_reductions([dict(r, mf=r["vg"]) for r in fig13_rows], set_name, "ismc")
        assert math.isfinite(red["ave_reduction_pct"]) and math.isfinite(red["max_reduction_pct"])


@pytest.fixture(scope="module")
def sweep():
    return ps.cee_sweep()


def test_sweep_newton_stays_under_one_micrometre_on_every_circle_at_every_lag(sweep):
    rows = [r for r in sweep if r["contour"].startswith("circle") and r["cee"] == "newton"]
    assert len(rows) == 8 * 5
    assert max(r["delta_max_um"] for r in rows) < 1.0


def test_sweep_tangent_line_degrades_with_lag(sweep):
    rows = [r for r in sweep if r["contour"].startswith("circle") and r["cee"] == "tangent"]
    for r in rows:
        if r["lag_mm"] == 5.0:
            assert r["delta_ave_um"] > 10.0, r
    # and with curvature: at one lag, the smallest circle is the worst
    at5 = sorted((r for r in rows if r["lag_mm"] == 5.0), key=lambda r: r["contour"])
    worst = max(at5, key=lambda r: r["delta_ave_um"])
    assert worst["contour"].startswith("circle r=5 ")


@pytest.mark.parametrize("hessian", ["approx", "full"])
def test_astroid_every_iteration_count_completes_finite_and_precise_in_the_ideal_preset(hessian):
    rows = [r for r in ps.astroid_iterations("ideal") if r["hessian"] == hessian]
    assert [r["iterations"] for r in rows] == list(range(1, 21))
    for r in rows:
        assert r["finite"] and not r["diverged"], r
        assert r["delta_max_um"] < 20.0, r


def test_astroid_lab_mf_newton_completes_and_beats_vg():
    rows, _ = ps.astroid("lab")
    by = {(r["controller"], r["cee"]): r for r in rows}
    for hess in ("approx", "full"):
        mf = by[("mf-ismc", f"newton ({hess} Hessian)")]
        assert not mf["diverged"]
        assert mf["contour_error_ave_um"] < by[("vg-ccc", "koren")]["contour_error_ave_um"]


def test_astroid_lab_mf_completes_for_every_iteration_count_and_hessian():
    for r in ps.astroid_iterations("lab"):
        assert r["finite"] and not r["diverged"], r


def test_fig12_monitor_does_not_change_the_run():
    # the static estimate rides along as a monitor: the trajectory must be that of the plain run
    # (in the controller's reading: in the paper's, the lab's tight tracking lets the tangent line
    # beat the damped Newton estimate, see docs/reproduction.md)
    from contour_gym.paper.cee_reading import CONTROLLER
    with_monitor = ps.fig12("lab", ks=[3], reading=CONTROLLER)
    rows, _ = ps.fig13("lab", sets=("R_pi",), ks=[3])
    assert with_monitor[0]["newton"]["delta_max_um"] < with_monitor[0]["static"]["delta_max_um"]
    from contour_gym import contours
    from contour_gym.sim.config import ControllerConfig, FeedConfig, lab_plant
    from contour_gym.sim.batch import Batch, StageSpec
    c = contours.make("circle", radius=15.0)
    a = Batch([StageSpec(c, FeedConfig(omega=math.pi), lab_plant(), ControllerConfig(monitor_cee="koren"))])
    b = Batch([StageSpec(c, FeedConfig(omega=math.pi), lab_plant(), ControllerConfig())])
    a.run()
    b.run()
    assert np.array_equal(a.S[:, :20], b.S[:, :20])
    assert a.metrics()[0]["contour_error_ave"] == b.metrics()[0]["contour_error_ave"]
    assert rows[0]["mf"]["contour_error_ave_um"] == pytest.approx(1e3 * b.metrics()[0]["contour_error_ave"])


def _mf_vs_vg(curve, omega, preset):
    from contour_gym.sim.config import ControllerConfig, FeedConfig, plant_preset
    from contour_gym.sim.batch import Batch, StageSpec
    feed = FeedConfig(omega=omega)
    batch = Batch([StageSpec(curve, feed, plant_preset(preset), ControllerConfig(kind=k))
                   for k in ("mf-ismc", "vg-ccc")])
    batch.run()
    return batch.metrics()


def test_default_guard_on_the_seven_cusp_hypocycloid():
    """The case that broke the old parameter window (MF-ISMC eps*_max 45.6 um against VG-CCC's 19.9 um):
    with the window in mm and the bumpless hand-over, MF-ISMC's eps*_max is at most VG-CCC's."""
    from contour_gym import contours
    mf, vg = _mf_vs_vg(contours.make("hypocycloid", r=4.0, n=7), math.pi, "ideal")
    assert not mf["diverged"] and mf["contour_error_max"] <= vg["contour_error_max"]
    assert mf["contour_error_ave"] < vg["contour_error_ave"]


@pytest.mark.parametrize("a_mm", [10.0, 80.0])
def test_default_guard_scales_with_the_astroid_on_the_bench(a_mm):
    """The same default window works on a 10 mm and an 80 mm astroid (at a feasible feed)."""
    from contour_gym import contours
    from contour_gym.sim.config import FeedConfig
    from contour_gym.sim.feasibility import max_feasible_omega
    curve = contours.make("astroid", a=a_mm)
    omega = min(math.pi, max_feasible_omega(curve, "bench", FeedConfig()))
    mf, vg = _mf_vs_vg(curve, omega, "bench")
    assert not mf["diverged"] and mf["contour_error_ave"] < vg["contour_error_ave"]


def test_guard_verdict_counts_the_cases_mf_loses():
    rows = [{"preset": "p", "contour": "c", "controller": "vg-ccc", "window_mm": None, "contour_error_ave_um": 2.0,
             "diverged": False},
            {"preset": "p", "contour": "c", "controller": "mf-ismc", "window_mm": 0.25, "contour_error_ave_um": 1.0,
             "diverged": False},
            {"preset": "p", "contour": "c", "controller": "mf-ismc", "window_mm": 4.0, "contour_error_ave_um": 3.0,
             "diverged": False}]
    assert ps.guard_verdict(rows, 0.25)["mf_not_better"] == []
    assert ps.guard_verdict(rows, 4.0)["mf_not_better"] == ["p c"]


# ------------------------------------------------------------------ Fig. 11 and Fig. 12 in the paper's reading
def _fig11_rows(dmax, dave):
    return [{"iterations": n, "delta_max_um": dmax[n], "delta_ave_um": dave[n]} for n in dmax]


def test_fig11_shape_reads_the_paper_s_three_statements():
    ns = (1, 5, 10, 20)
    # near zero from N = 5 and delta_max a little lower at N = 10: the paper's shape
    good = ps.fig11_shape(_fig11_rows(dict(zip(ns, (4.0, 0.2, 0.01, 1e-5))), dict(zip(ns, (2.5, 0.01, 1e-4, 1e-9)))))
    assert good["holds"]
    # flat at round-off from N = 2: delta_max is not falling to N = 10 (the controller's reading)
    flat = ps.fig11_shape(_fig11_rows(dict(zip(ns, (4e-9, 3e-12, 3e-12, 3e-12))), dict(zip(ns, (6e-11,) + (7e-13,) * 3))))
    assert flat["ave_near_zero_from_5"] and not flat["max_falls_to_10"] and not flat["holds"]
    # a slow estimate: delta_ave at N = 5 still far from zero
    slow = ps.fig11_shape(_fig11_rows(dict(zip(ns, (4.0, 3.0, 2.0, 1.0))), dict(zip(ns, (2.5, 1.5, 0.8, 0.4)))))
    assert not slow["ave_near_zero_from_5"] and not slow["no_gain_beyond_10"] and not slow["holds"]
    with pytest.raises(ValueError, match="N = 1, 5, 10 and 20"):
        ps.fig11_shape(_fig11_rows({1: 1.0, 5: 0.1}, {1: 1.0, 5: 0.1}))


def test_fig12_verdict_is_within_a_decade_of_the_paper_s_factors_either_way():
    paper = ps.PAPER["fig12"]
    exact = ps.fig12_verdict(dict(paper))
    assert exact["holds"] and exact["log10_distance"] == 0.0
    edge = ps.fig12_verdict({"delta_max_factor": paper["delta_max_factor"] / 9.9, "delta_ave_factor": paper["delta_ave_factor"] * 9.9})
    assert edge["holds"]
    assert not ps.fig12_verdict({"delta_max_factor": paper["delta_max_factor"] * 10.1,
                                 "delta_ave_factor": paper["delta_ave_factor"]})["holds"]
    round_off = ps.fig12_verdict({"delta_max_factor": 1.2e5, "delta_ave_factor": 8.9e3})  # the controller's reading
    assert not round_off["delta_max_within"] and not round_off["delta_ave_within"]


def test_fig11_and_fig12_on_the_bench_in_the_reading_reproduce_uses():
    """The issue's target: Fig. 11's shape and Fig. 12's factors within x10 of x37 / x81 on the bench
    preset, with the reading reproduce uses (cee_reading.FIGURE_READINGS; its beta is chosen by
    benchmarks/studies/cee_reading.py: rerun it with --write when the bench preset changes)."""
    from contour_gym.paper.cee_reading import FIGURE_READINGS

    assert FIGURE_READINGS["fig11"] is FIGURE_READINGS["fig12"]
    rows = ps.fig11("bench", [1, 5, 10, 20])
    shape = ps.fig11_shape(rows)
    assert shape["holds"], shape
    f12 = ps.fig12("bench")
    assert {r["static_cee"] for r in f12} == {FIGURE_READINGS["fig12"].static_cee}
    verdict = ps.fig12_verdict(ps.fig12_factors(f12))
    assert verdict["holds"], (ps.fig12_factors(f12), verdict)


def test_the_controller_reading_sits_at_round_off_in_fig11():
    """Why Fig. 11/12 take their own reading: with the controller's warm start and full step the
    estimate is exact to round-off from N = 2 on the bench, so Fig. 11 is flat."""
    from contour_gym.paper.cee_reading import CONTROLLER

    rows = ps.fig11("bench", [1, 5, 10, 20], reading=CONTROLLER)
    assert all(r["reading"] == "controller" for r in rows)
    shape = ps.fig11_shape(rows)
    assert not shape["max_falls_to_10"] and shape["delta_max_um"][5] < 1e3 * ps.DELTA_FLOOR_UM


def test_fig13_keeps_the_controller_reading():
    """Fig. 13 compares the controllers as they run: the reading is the controller's defaults, and
    its MF-ISMC row is the run of ControllerConfig() itself."""
    from contour_gym import contours
    from contour_gym.paper.cee_reading import CONTROLLER, FIGURE_READINGS
    from contour_gym.sim.config import ControllerConfig, FeedConfig, NewtonConfig, plant_preset
    from contour_gym.sim.batch import Batch, StageSpec

    assert FIGURE_READINGS["fig13"] == CONTROLLER and CONTROLLER.newton() == NewtonConfig()
    rows, _ = ps.fig13("bench", sets=("R_pi",), ks=[2])
    batch = Batch([StageSpec(contours.make("circle", radius=10.0), FeedConfig(omega=math.pi), plant_preset("bench"),
                             ControllerConfig())])
    batch.run()
    assert rows[0]["reading"] == "controller"
    assert rows[0]["mf"]["contour_error_ave_um"] == pytest.approx(1e3 * batch.metrics()[0]["contour_error_ave"], rel=1e-15)
