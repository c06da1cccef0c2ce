"""Frozen, validated configuration of the stage, the feed and the controller, and the presets.

Units: mm, s, V, rad. Every field has the paper's value (or the reconstruction of
NOTES.md) as its default; a bad value raises ValueError naming the field, the value
and the allowed range. ``pack()`` turns a config into the float64 row of the kernel
(see kernels/layout.py).
"""
import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any, Dict, Tuple, Union

import numpy as np

from .discretize import mode_coefficients
from .cutting import check_cutting_windows
from .loads import check_load_windows
from ..kernels import layout as K
from ..validation import check_choice, check_int, check_pair, check_range

Pair = Tuple[float, float]

#: the paper's identified axis models (31)-(32)
NOMINAL_K: Pair = (28.2, 41.8)  # mm/(V s)
NOMINAL_TAU: Pair = (0.11, 0.17)  # s
#: the lowest nominal feed of a velocity-dependent cutting load (mm/s, 60 mm/min): the kernel holds
#: the load over a sample, whose step (TAU_S / tau)(1 + k e level / v_nom) stays below 1 at v_nom for
#: a level below the rail there (tests/test_cut_damping.py checks the bench's ranges)
MIN_CUTTING_FEED = 1.0


@dataclass(frozen=True)
class PlantConfig:
    """The true two-axis stage, its encoder and its drive (mm, s, V).

    Friction is the stick-slip model (28)-(29): ``friction_pos`` opposes v > 0,
    ``friction_neg`` (a magnitude) opposes v < 0, and an axis at rest sticks while
    the drive input is in [-friction_neg, friction_pos].

    Loads within a run (sim/loads.py, whose LOAD_EFFECTS gives their reasons and plausible
    ranges): a load step (``disturbance_level`` V at the drive input from
    ``disturbance_time``), intermittent loads (``load_windows``: up to 8 windows
    (t_on s, t_off s, level_x V, level_y V), on for t_on <= t < t_off, added to the step)
    and a friction change (both friction levels, and so the break-away, times
    ``friction_change_factor`` from ``friction_change_time``). A cutting load (sim/cutting.py):
    ``cutting_level`` V per axis against the reference's direction while one of
    ``cutting_windows`` (up to 16 (t_on s, t_off s), on for t_on <= t < t_off: the tool engaged,
    contours/engagement.py) is on; with ``cutting_exponent`` e > 0 (a fixed spindle speed) the
    level is times (max(v_t, 0) / ``cutting_feed``)^e, v_t the motor's velocity along the path
    (mm/s) and cutting_feed the nominal feed (mm/s) it holds at. The defaults are no load.
    """

    k: Pair = NOMINAL_K  # DC gain (mm/(V s))
    tau: Pair = NOMINAL_TAU  # time constant (s)
    friction_pos: Pair = (0.84, 0.84)  # V
    friction_neg: Pair = (0.91, 0.84)  # V
    u_max: float = 10.0  # drive saturation (V)
    dac_bits: int = 16  # command quantization over [-u_max, u_max]; 0 = off
    encoder_counts_per_mm: float = 8000.0  # incremental counter (truncates to the count); 0 = exact position
    encoder_noise_counts: float = 0.0  # interpolation noise before counting, std in counts
    delay_samples: int = 0  # computation delay (samples of 0.1 ms)
    velocity_filter_bandwidth: float = 0.0  # rad/s on encoder differences; 0 = true velocity
    disturbance_level: Pair = (0.0, 0.0)  # external disturbance at the drive input (V)
    disturbance_time: Pair = (0.0, 0.0)  # when it steps on (s); 0 = from the start
    drive_bandwidth: float = 0.0  # rad/s, the servo drive's current loop; 0 = ideal (instant)
    mode_frequency: Pair = (0.0, 0.0)  # Hz, motor-to-table structural mode; 0 = rigid
    mode_damping: Pair = (0.05, 0.05)  # damping ratio of that mode (-)
    cee_delay_samples: int = 0  # transport delay of the CEE from its own board (samples)
    friction_ripple: Pair = (0.0, 0.0)  # friction level varies by +-this fraction along travel
    friction_ripple_period: Pair = (5.0, 5.0)  # mm of travel per period of that variation
    force_ripple: Pair = (0.0, 0.0)  # motor force ripple (cogging) amplitude, V at the drive input
    force_ripple_period: Pair = (1.0, 1.0)  # mm of travel per cogging period
    stiction_excess: Pair = (0.0, 0.0)  # an axis at rest breaks away at (1 + this) x its friction level
    load_windows: Tuple[Tuple[float, float, float, float], ...] = ()  # (t_on s, t_off s, level_x V, level_y V)
    friction_change_factor: Pair = (1.0, 1.0)  # friction levels times this from friction_change_time (-)
    friction_change_time: Pair = (0.0, 0.0)  # s
    cutting_level: Pair = (0.0, 0.0)  # V at the drive input, against the feed while engaged (sim/cutting.py)
    cutting_windows: Tuple[Tuple[float, float], ...] = ()  # (t_on s, t_off s): the tool engaged
    cutting_exponent: float = 0.0  # e = 1 - m_c with a fixed spindle speed (-); 0 = a constant level
    cutting_feed: float = 0.0  # nominal feed v_nom (mm/s) the level holds at; needed when e > 0

    def __post_init__(self) -> None:
        _set(self, "k", check_pair("k", self.k, 0.0, 1e6, low_open=True))
        _set(self, "tau", check_pair("tau", self.tau, 1e-5, 100.0))
        _set(self, "friction_pos", check_pair("friction_pos", self.friction_pos, 0.0, 100.0))
        _set(self, "friction_neg", check_pair("friction_neg", self.friction_neg, 0.0, 100.0))
        _set(self, "u_max", check_range("u_max", self.u_max, 0.0, 1e3, low_open=True))
        _set(self, "dac_bits", check_int("dac_bits", self.dac_bits, 0, 32))
        _set(self, "encoder_counts_per_mm", check_range("encoder_counts_per_mm", self.encoder_counts_per_mm, 0.0, 1e9))
        _set(self, "encoder_noise_counts", check_range("encoder_noise_counts", self.encoder_noise_counts, 0.0, 0.5))
        if self.encoder_noise_counts > 0.0 and self.encoder_counts_per_mm == 0.0:
            raise ValueError(f"encoder_noise_counts = {self.encoder_noise_counts!r} needs an encoder: "
                             "encoder_counts_per_mm = 0.0 is outside the allowed range (0, 1e9] then")
        _set(self, "delay_samples", check_int("delay_samples", self.delay_samples, 0, K.MAX_DELAY))
        _set(self, "velocity_filter_bandwidth",
             check_range("velocity_filter_bandwidth", self.velocity_filter_bandwidth, 0.0, 1e6))
        _set(self, "disturbance_level", check_pair("disturbance_level", self.disturbance_level, -100.0, 100.0))
        _set(self, "disturbance_time", check_pair("disturbance_time", self.disturbance_time, 0.0, 1e6))
        _set(self, "drive_bandwidth", check_range("drive_bandwidth", self.drive_bandwidth, 0.0, 1e6))
        _set(self, "mode_frequency", check_pair("mode_frequency", self.mode_frequency, 0.0, 2000.0))
        _set(self, "mode_damping", check_pair("mode_damping", self.mode_damping, 0.001, 0.99))
        _set(self, "cee_delay_samples", check_int("cee_delay_samples", self.cee_delay_samples, 0, K.MAX_DELAY))
        _set(self, "friction_ripple", check_pair("friction_ripple", self.friction_ripple, 0.0, 0.9))
        _set(self, "friction_ripple_period",
             check_pair("friction_ripple_period", self.friction_ripple_period, 0.01, 1e4))
        _set(self, "force_ripple", check_pair("force_ripple", self.force_ripple, 0.0, 10.0))
        _set(self, "force_ripple_period", check_pair("force_ripple_period", self.force_ripple_period, 0.01, 1e4))
        _set(self, "stiction_excess", check_pair("stiction_excess", self.stiction_excess, 0.0, 2.0))
        _set(self, "load_windows", check_load_windows(self.load_windows))
        _set(self, "friction_change_factor",
             check_pair("friction_change_factor", self.friction_change_factor, 0.05, 20.0))
        _set(self, "friction_change_time", check_pair("friction_change_time", self.friction_change_time, 0.0, 1e6))
        _set(self, "cutting_level", check_pair("cutting_level", self.cutting_level, 0.0, 100.0))
        _set(self, "cutting_windows", check_cutting_windows(self.cutting_windows))
        _set(self, "cutting_exponent", check_range("cutting_exponent", self.cutting_exponent, 0.0, 1.0))
        _set(self, "cutting_feed", check_range("cutting_feed", self.cutting_feed, 0.0, 1e4))
        if self.cutting_exponent > 0.0 and not self.cutting_feed >= MIN_CUTTING_FEED:
            raise ValueError(f"cutting_feed = {self.cutting_feed!r} mm/s must be in [{MIN_CUTTING_FEED!r}, 1e4] mm/s "
                             f"with cutting_exponent = {self.cutting_exponent!r} > 0: the nominal feed the level holds at")

    def replace(self, **changes: Any) -> "PlantConfig":
        return dataclasses.replace(self, **changes)

    def pack(self) -> np.ndarray:
        row = np.zeros(K.NP)
        row[K.P_K:K.P_K + 2] = self.k
        row[K.P_TAU:K.P_TAU + 2] = self.tau
        row[K.P_FPOS:K.P_FPOS + 2] = self.friction_pos
        row[K.P_FNEG:K.P_FNEG + 2] = self.friction_neg
        row[K.P_UMAX] = self.u_max
        row[K.P_DAC_LSB] = 2.0 * self.u_max / 2.0 ** self.dac_bits if self.dac_bits > 0 else 0.0
        row[K.P_ENC_LSB] = 1.0 / self.encoder_counts_per_mm if self.encoder_counts_per_mm > 0 else 0.0
        row[K.P_NOISE] = self.encoder_noise_counts * row[K.P_ENC_LSB]  # std in mm
        row[K.P_DELAY] = self.delay_samples
        row[K.P_VEL_W] = self.velocity_filter_bandwidth
        row[K.P_DIST_LEVEL:K.P_DIST_LEVEL + 2] = self.disturbance_level
        row[K.P_DIST_TIME:K.P_DIST_TIME + 2] = self.disturbance_time
        row[K.P_DRIVE_W] = self.drive_bandwidth
        row[K.P_CEE_DELAY] = self.cee_delay_samples
        for i in range(2):
            row[K.P_MODE_F + i] = self.mode_frequency[i]
            if self.mode_frequency[i] > 0.0:
                row[K.P_MODE + 10 * i:K.P_MODE + 10 * i + 10] = mode_coefficients(
                    self.mode_frequency[i], self.mode_damping[i], K.TAU_S)
        row[K.P_FRIC_RIP:K.P_FRIC_RIP + 2] = self.friction_ripple
        row[K.P_FRIC_RIP_CPM:K.P_FRIC_RIP_CPM + 2] = 1.0 / np.array(self.friction_ripple_period)
        row[K.P_FORCE_RIP:K.P_FORCE_RIP + 2] = self.force_ripple
        row[K.P_FORCE_RIP_CPM:K.P_FORCE_RIP_CPM + 2] = 1.0 / np.array(self.force_ripple_period)
        row[K.P_STICK:K.P_STICK + 2] = self.stiction_excess
        row[K.P_LOAD_N] = len(self.load_windows)
        for w, window in enumerate(self.load_windows):
            row[K.P_LOAD_WIN + 4 * w:K.P_LOAD_WIN + 4 * w + 4] = window
        row[K.P_FRIC_FACTOR:K.P_FRIC_FACTOR + 2] = self.friction_change_factor
        row[K.P_FRIC_TIME:K.P_FRIC_TIME + 2] = self.friction_change_time
        if any(self.cutting_level):  # no level: no windows in the row, the kernel skips the term
            row[K.P_CUT_LEVEL:K.P_CUT_LEVEL + 2] = self.cutting_level
            row[K.P_CUT_N] = len(self.cutting_windows)
            for w, window in enumerate(self.cutting_windows):
                row[K.P_CUT_WIN + 2 * w:K.P_CUT_WIN + 2 * w + 2] = window
            if self.cutting_exponent > 0.0:
                row[K.P_CUT_EXP] = self.cutting_exponent
                row[K.P_CUT_VNOM] = self.cutting_feed
        return row

    def as_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def ideal_plant(**overrides: Any) -> PlantConfig:
    """The plant equals the controller's nominal model; the controller sees the true velocity."""
    return PlantConfig(**overrides)


def lab_plant(**overrides: Any) -> PlantConfig:
    """Plant mismatch, one sample of delay, filtered encoder velocity and a fifth of a count of
    interpolation noise; mild enough that every case of the paper and held-out suites is feasible."""
    base = dict(
        k=(NOMINAL_K[0], NOMINAL_K[1] * 1.2),
        tau=(NOMINAL_TAU[0] * 1.1, NOMINAL_TAU[1] * 0.8),
        delay_samples=1,
        velocity_filter_bandwidth=3000.0,
        encoder_noise_counts=0.2,
    )
    base.update(overrides)
    return PlantConfig(**base)


#: What a real bench has and the ideal model lacks: for each effect, the reason and the range a
#: motion-control engineer would call plausible for a stage of this size (units of the field).
BENCH_EFFECTS = {
    "drive_bandwidth": ("current loop of a PWM servo drive, typically 1-3 kHz", (6283.0, 18850.0)),
    "mode_frequency": ("first axial mode of a ball-screw table (screw, coupling, nut), 40-400 Hz",
                       (40.0, 400.0)),
    "mode_damping": ("that mode is lightly damped", (0.01, 0.1)),
    "cee_delay_samples": ("the CEE runs on a second board linked through an Ethernet hub (Fig. 6): read, "
                          "compute and write back take up to 0.8 ms", (0, 8)),
    "friction_ripple": ("friction varies along travel (screw preload, way waviness), fraction of the level",
                        (0.0, 0.3)),
    "friction_ripple_period": ("its period: a screw lead or a waviness wavelength (mm)", (2.0, 20.0)),
    "force_ripple": ("motor cogging and commutation ripple, V at the drive input", (0.0, 0.3)),
    "force_ripple_period": ("its period in table travel (mm): a harmonic of the motor's turn on the screw",
                            (0.1, 30.0)),
    "encoder_noise_counts": ("interpolation noise of the encoder, std in counts", (0.0, 0.3)),
    "stiction_excess": ("break-away (static) friction above the sliding level; the paper's levels (28)-(29) "
                        "average stiction and Coulomb friction", (0.0, 0.5)),
}


def bench_plant(**overrides: Any) -> PlantConfig:
    """The lab plant plus the bench effects: BENCH_FIXED (representative values, not fitted)
    and BENCH_CALIBRATION (the two effects Fig. 13 identifies, fitted by
    benchmarks/calibration/calibrate_bench.py under the constraint that no closed loop of the
    paper's, VG-CCC's or the tuned gains sings; the fit, its frontier and the loss profiles are
    in docs/bench.md). Every value lies inside its BENCH_EFFECTS range."""
    if not overrides:
        return _bench_preset()  # frozen, so one instance serves every caller (resets draw around it)
    base = dict(_bench_preset().as_dict())
    base.update(overrides)
    return PlantConfig(**base)


@functools.lru_cache(maxsize=1)
def _bench_preset() -> "PlantConfig":
    base = dict(lab_plant().as_dict())
    base.update(BENCH_FIXED)
    base.update(BENCH_CALIBRATION)
    return PlantConfig(**base)


#: the effects the calibration fits: Fig. 13 moves with them (the others' loss profiles are flat)
BENCH_FITTED = ("cee_delay_samples", "drive_bandwidth")

#: bench effects at representative values of such a stage (documented in BENCH_EFFECTS), not
#: fitted: Fig. 13 cannot tell their values apart (calibrate_bench.py prints their loss profiles)
BENCH_FIXED: Dict[str, Any] = {
    "friction_ripple": (0.1, 0.1),  # 10 % of the friction level along travel
    "friction_ripple_period": (5.0, 5.0),  # a 5 mm screw lead
    "force_ripple": (0.05, 0.05),  # V: half a percent of the rail
    "force_ripple_period": (5.0 / 6.0, 5.0 / 6.0),  # a three-phase motor's sixth harmonic per turn of the 5 mm screw
    "stiction_excess": (0.2, 0.2),  # break-away 20 % above sliding, typical of lubricated ways
    "mode_frequency": (300.0, 375.0),
    "mode_damping": (0.05, 0.05),
}

# written by benchmarks/calibration/calibrate_bench.py --write; do not edit by hand
# calibration begins
BENCH_CALIBRATION: Dict[str, Any] = {
    'cee_delay_samples': 0,
    'drive_bandwidth': 17200.827082490025,
}
# calibration ends


PLANT_PRESETS = {"ideal": ideal_plant, "lab": lab_plant, "bench": bench_plant}


def plant_preset(name: Union[str, PlantConfig], **overrides: Any) -> PlantConfig:
    """A preset by name ("ideal", "lab" or "bench") with field overrides, or a PlantConfig as it is."""
    if isinstance(name, PlantConfig):
        return name.replace(**overrides) if overrides else name
    check_choice("plant", name, PLANT_PRESETS)
    return PLANT_PRESETS[name](**overrides)


@dataclass(frozen=True)
class FeedConfig:
    """The reference parameter schedule: theta_dot ramps from 0 to omega by a quintic smoothstep.

    ``omega`` (rad/s) is the steady parameter rate; for a circle it is omega_c of
    (33), so feedrate = omega * radius (mm/s). ``revolutions`` passes of the contour
    follow the ramp (an open contour takes at most one).

    ``stop_time`` > 0 (s) ends the run with a stop: theta_dot decelerates to rest by the
    start ramp's smoothstep mirrored, over stop_time, so that the reference comes to rest
    exactly at the end of the passes (theta0 + 2 pi revolutions), then stays there for
    ``dwell_time`` (s) while the stage settles; the run's metrics then include the stop's
    overshoot and settling time (sim/metrics.py). 0 (the default) ends the run at full feed.
    """

    omega: float = math.pi  # rad/s
    ramp_time: float = 0.25  # s
    theta0: float = 0.0  # rad
    revolutions: float = 1.0
    stop_time: float = 0.0  # s of deceleration to rest at the end; 0 = the run ends at full feed
    dwell_time: float = 0.25  # s at rest after a stop (only with stop_time > 0)

    def __post_init__(self) -> None:
        _set(self, "omega", check_range("omega", self.omega, 0.0, 1e4, low_open=True))
        _set(self, "ramp_time", check_range("ramp_time", self.ramp_time, 0.0, 100.0))
        _set(self, "theta0", check_range("theta0", self.theta0, -1e6, 1e6))
        _set(self, "revolutions", check_range("revolutions", self.revolutions, 0.0, 1e4, low_open=True))
        _set(self, "stop_time", check_range("stop_time", self.stop_time, 0.0, 100.0))
        _set(self, "dwell_time", check_range("dwell_time", self.dwell_time, 0.0, 100.0))
        if self.stop_time > 0.0:
            full = self.revolutions * 2.0 * math.pi / self.omega  # s the passes take at full rate
            if full < 0.5 * (self.ramp_time + self.stop_time):
                raise ValueError(
                    f"stop_time = {self.stop_time!r}: the deceleration must start after the start ramp, so "
                    f"stop_time must be in (0, {max(2.0 * full - self.ramp_time, 0.0):.6g}] s for these passes "
                    f"({self.revolutions:g} at {self.omega:g} rad/s after a {self.ramp_time:g} s ramp)")

    @property
    def stop_start(self) -> float:
        """When the deceleration starts (s; with stop_time > 0)."""
        return self.ramp_time * 0.5 + self.revolutions * 2.0 * math.pi / self.omega - 0.5 * self.stop_time

    @property
    def rest_time(self) -> float:
        """When the reference comes to rest (s): the end of the passes; without a stop, the run's end."""
        return self.ramp_time * 0.5 + self.revolutions * 2.0 * math.pi / self.omega + 0.5 * self.stop_time

    @property
    def duration(self) -> float:
        """Run length (s): the ramp, then the passes at full rate (the ramp covers omega * ramp / 2),
        and with a stop, its second half (the deceleration covers omega * stop_time / 2) and the dwell."""
        passes = self.ramp_time * 0.5 + self.revolutions * 2.0 * math.pi / self.omega
        if self.stop_time > 0.0:
            return passes + 0.5 * self.stop_time + self.dwell_time
        return passes

    @property
    def n_samples(self) -> int:
        return int(round(self.duration / K.TAU_S))

    def pack(self) -> np.ndarray:
        row = np.zeros(K.NF)
        row[K.F_OMEGA] = self.omega
        row[K.F_RAMP] = self.ramp_time
        row[K.F_THETA0] = self.theta0
        row[K.F_KIND] = K.FEED_RATE
        if self.stop_time > 0.0:
            row[K.F_KIND] = K.FEED_RATE_STOP
            row[K.F_STOP_START] = self.stop_start
            row[K.F_STOP_TIME] = self.stop_time
        return row


CONTROLLERS = {"mf-ismc": K.CTRL_ISMC, "ismc": K.CTRL_ISMC, "vg-ccc": K.CTRL_VG}
CEES = {"none": K.CEE_NONE, "newton": K.CEE_NEWTON, "tangent": K.CEE_TANGENT, "koren": K.CEE_KOREN,
        "osculating": K.CEE_OSCULATING}
HESSIANS = {"approx": 0, "full": 1}
#: the Newton warm start: the share of the reference's advance theta_dot tau_s added to theta_hat(m-1)
WARM_STARTS = {"advance": 1.0, "previous": 0.0}


@dataclass(frozen=True)
class NewtonConfig:
    """The Newton CEE: N iterations per sample of theta <- theta - beta g / h, with guards.

    ``warm_start``: where each sample's iterations start. "advance" (the default, NOTES.md's
    reconstruction of Fig. 2) is theta_hat(m-1) + theta_dot tau_s, the last estimate moved
    on by the reference's own advance; "previous" is Remark 3's plain theta_hat(m-1) ("at
    each step one can initialize theta_hat using the final estimate of theta* from the last
    step"), which leaves the iterations a lag of about one sample's feed to remove.
    ``step_fraction`` is beta in (0, 1]: 1 takes the full Newton step g / h; a smaller beta
    takes that fraction of it (a damped step), so near the root the parameter error
    shrinks by (1 - beta) per iteration, the discrete counterpart of Remark 2's
    d/dt theta_tilde = -alpha theta_tilde (13) with the continuous law (8) (beta =
    alpha tau_s / N is its forward-Euler step).
    ``hessian``: "approx" is (11), |r'|^2; "full" is (10). ``window_mm`` keeps the
    estimated foot point within +-window_mm of arc length of the reference point (the
    kernel turns it into parameter units each sample from |r'| and |r''|, so it means
    the same on a small and a large contour and stays finite at a cusp), and
    ``dual_start`` also runs the iterations from the reference parameter, keeping the end
    closer to the position, with a bumpless hand-over of the CEE's derivative filter:
    both are reconstructions (NOTES.md) that keep the estimate on the right branch at
    cusps; set window_mm = 0 and dual_start = False for the plain algorithm.
    ``h_floor_rel`` floors h at h_floor_rel * (length / period)^2, the contour's mean
    |r'|^2, so the guard scales with the contour's size.
    """

    iterations: int = 10
    hessian: str = "approx"
    step_fraction: float = 1.0
    filter_bandwidth: float = 0.0  # rad/s low-pass on the correction; 0 = off
    window_mm: float = 0.25  # mm of arc length; 0 = off (best of 0.05-4 mm in the guard study, see README)
    dual_start: bool = True
    h_floor_rel: float = 1e-6  # fraction of the contour's mean |r'|^2
    step_max: float = 0.1  # rad
    warm_start: str = "advance"  # "advance": theta_hat(m-1) + theta_dot tau_s; "previous": theta_hat(m-1)

    def __post_init__(self) -> None:
        _set(self, "iterations", check_int("iterations", self.iterations, 1, 1000))
        check_choice("hessian", self.hessian, HESSIANS)
        check_choice("warm_start", self.warm_start, WARM_STARTS)
        _set(self, "step_fraction", check_range("step_fraction", self.step_fraction, 0.0, 1.0, low_open=True))
        _set(self, "filter_bandwidth", check_range("filter_bandwidth", self.filter_bandwidth, 0.0, 1e6))
        _set(self, "window_mm", check_range("window_mm", self.window_mm, 0.0, 1e4))
        _set(self, "dual_start", bool(self.dual_start))
        _set(self, "h_floor_rel", check_range("h_floor_rel", self.h_floor_rel, 0.0, 1.0, low_open=True))
        _set(self, "step_max", check_range("step_max", self.step_max, 0.0, 10.0, low_open=True))


@dataclass(frozen=True)
class ControllerConfig:
    """The controller: kind, the nominal model it was designed on, its gains and its CEE.

    ``kind``: "mf-ismc" (ISMC on the modified errors (15)-(16)), "ismc" (gamma
    forced to 0) or "vg-ccc" (plain ISMC plus G_c(s) = gc_p + gc_d s on the CEE
    vector, the Fig. 9 reconstruction; its CEE defaults to Koren-Lo).
    Gains per axis take a number (both axes) or a pair. Units: a, b in 1/s, mu in
    mm/s, c in V s/mm... (the adaptive law dd_hat/dt = -c sigma), d_bar in V.
    ``cee`` (the estimate the controller uses) and ``monitor_cee`` (one computed beside it
    on the same positions, changing nothing, as Fig. 12 compares them): "newton" (Section
    II, with ``newton``'s options), or a static estimate at the reference point: "tangent"
    (Remark 1's tangent-line estimate: the distance to the contour's tangent at the
    reference point, (6)-(7)), "koren" (Koren-Lo's second-order variable gain) or
    "osculating" (the osculating circle); "none" leaves the monitor unused.
    """

    kind: str = "mf-ismc"
    k_nominal: Pair = NOMINAL_K
    tau_nominal: Pair = NOMINAL_TAU
    gamma: float = 20.0
    a: Pair = (20.0, 20.0)
    b: Pair = (20.0, 20.0)
    kappa: Pair = (4.0, 4.0)
    mu: Pair = (0.125, 0.125)
    c: Pair = (50.0, 50.0)
    d_bar: float = 1.5
    eps_filter_bandwidth: float = 3000.0  # rad/s, w_i
    gc_p: float = 5.0  # V/mm
    gc_d: float = 0.5  # V s/mm
    cee: str = ""  # "" = the kind's own: newton for the ISMC kinds, koren for vg-ccc
    monitor_cee: str = "none"
    newton: NewtonConfig = field(default_factory=NewtonConfig)
    error_limit: float = 1.0  # mm: a stage past this contour error is stopped as diverged

    def __post_init__(self) -> None:
        check_choice("controller", self.kind, CONTROLLERS)
        _set(self, "k_nominal", check_pair("k_nominal", self.k_nominal, 0.0, 1e6, low_open=True))
        _set(self, "tau_nominal", check_pair("tau_nominal", self.tau_nominal, 1e-5, 100.0))
        _set(self, "gamma", check_range("gamma", self.gamma, 0.0, 1e4))
        _set(self, "a", check_pair("a", self.a, 0.0, 1e5, low_open=True))
        _set(self, "b", check_pair("b", self.b, 0.0, 1e5, low_open=True))
        _set(self, "kappa", check_pair("kappa", self.kappa, 0.0, 1e4))
        _set(self, "mu", check_pair("mu", self.mu, 0.0, 1e4, low_open=True))
        _set(self, "c", check_pair("c", self.c, 0.0, 1e6))
        _set(self, "d_bar", check_range("d_bar", self.d_bar, 0.0, 100.0))
        _set(self, "eps_filter_bandwidth",
             check_range("eps_filter_bandwidth", self.eps_filter_bandwidth, 0.0, 1e6, low_open=True))
        _set(self, "gc_p", check_range("gc_p", self.gc_p, 0.0, 1e4))
        _set(self, "gc_d", check_range("gc_d", self.gc_d, 0.0, 1e4))
        if not self.cee:
            _set(self, "cee", "koren" if self.kind == "vg-ccc" else "newton")
        check_choice("cee", self.cee, [c for c in CEES if c != "none"])
        check_choice("monitor_cee", self.monitor_cee, CEES)
        if not isinstance(self.newton, NewtonConfig):
            _set(self, "newton", NewtonConfig(**dict(self.newton)))
        _set(self, "error_limit", check_range("error_limit", self.error_limit, 0.0, 1e4, low_open=True))

    def replace(self, **changes: Any) -> "ControllerConfig":
        return dataclasses.replace(self, **changes)

    @property
    def effective_gamma(self) -> float:
        return self.gamma if self.kind == "mf-ismc" else 0.0

    def pack(self, speed_scale: float) -> np.ndarray:
        """The kernel's row; ``speed_scale`` (mm/rad) is the contour's length / period, which
        scales the Newton h floor (contours.Contour.speed_scale())."""
        speed_scale = check_range("speed_scale", speed_scale, 0.0, 1e9, low_open=True)
        row = np.zeros(K.NC)
        row[K.C_KIND] = CONTROLLERS[self.kind]
        row[K.C_KNOM:K.C_KNOM + 2] = self.k_nominal
        row[K.C_TAUNOM:K.C_TAUNOM + 2] = self.tau_nominal
        row[K.C_GAMMA] = self.effective_gamma
        row[K.C_A:K.C_A + 2] = self.a
        row[K.C_B:K.C_B + 2] = self.b
        row[K.C_KAPPA:K.C_KAPPA + 2] = self.kappa
        row[K.C_MU:K.C_MU + 2] = self.mu
        row[K.C_C:K.C_C + 2] = self.c
        row[K.C_DBAR] = self.d_bar
        row[K.C_WEPS] = self.eps_filter_bandwidth
        row[K.C_GCP] = self.gc_p
        row[K.C_GCD] = self.gc_d
        row[K.C_CEE] = CEES[self.cee]
        row[K.C_MON_CEE] = CEES[self.monitor_cee]
        nw = self.newton
        row[K.C_N] = nw.iterations
        row[K.C_HESS] = HESSIANS[nw.hessian]
        row[K.C_BETA] = nw.step_fraction
        row[K.C_FILT_W] = nw.filter_bandwidth
        row[K.C_WINDOW] = nw.window_mm
        row[K.C_DUAL] = 1.0 if nw.dual_start else 0.0
        row[K.C_HFLOOR] = nw.h_floor_rel * speed_scale * speed_scale
        row[K.C_STEP_MAX] = nw.step_max
        row[K.C_WARM_ADVANCE] = WARM_STARTS[nw.warm_start]
        row[K.C_ERR_LIMIT] = self.error_limit
        return row

    def as_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)
