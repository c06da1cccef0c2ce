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
    with_monitor = ps.fig12("lab", ks=[3])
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
