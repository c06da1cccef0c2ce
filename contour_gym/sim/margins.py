"""Stability margins of the linearised axis loops: gain margin (dB), phase margin (deg), crossover (Hz).

What a servo engineer reads first of a gain setting: how far the loop is from singing. Each
axis loop is linearised about a motion along a straight path and written in discrete time at
the kernel's 10 kHz, sample for sample as kernels/loop.py runs it:

- the plant: the exact zero-order-hold step of dv/dt = -v/tau + (k/tau) u (the true k, tau);
- the computation delay (PlantConfig.delay_samples) on the command and the drive's current
  loop as a first-order lag (drive_bandwidth, its mean over the sample drives the motor);
- the velocity the controller sees: the motor's true one, or the filtered encoder difference
  (velocity_filter_bandwidth);
- ISMC (20)-(23) with the switching term linearised inside its boundary layer
  (kappa mu sat(sigma / mu) = kappa sigma for |sigma| < mu, and dq/dt = -b q + sigma there), and
  the adaptive estimate dd_hat/dt = -c sigma inside its projection bound (both by forward Euler);
- the CEE: on a straight path every estimate is the error's component along the normal (the
  Newton iteration's residual along the path is left out); its derivative filter (w_i) and the
  CEE board's transport delay (cee_delay_samples) are in.

Two loops per axis: ``normal``, with the path's normal along the axis, where the cross-coupled
terms act in full (MF-ISMC's modified errors p + gamma eps, v + gamma d eps/dt; VG-CCC's
gc_p eps + gc_d d eps/dt), and ``tangent``, the path along the axis, the plain ISMC loop. For
equal axes the two-axis loop splits into exactly these two at any path direction; with unequal
axes a slanted path couples them a little. Left out, as they have no small-signal gain or are
not feedback: Coulomb friction (a constant level while moving; stick-slip at reversals is not
linear), quantization, saturation, the structural mode (the encoder is on the motor, so the
table is outside the loop) and the position-dependent ripples.

The loop is broken at the command (the controller's output, before the delay): L(z) is minus
the controller's output per unit injected there, so 1 + L = 0 is the closed loop. The gain
margin is the factor (dB) by which the loop gain may rise before a pole leaves the unit circle;
``gain_margin_low_db`` the factor (negative dB) it may fall, when the loop is only conditionally
stable (a double integrator: the plant's and d_hat's); the phase margin is 180 deg + angle L at
the gain crossover (the lowest of them, with its frequency, when there are several).
"""
import functools
import math
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from ..kernels import layout as K
from .config import ControllerConfig, PlantConfig
from .cutting import CuttingModel

#: frequency grid of the crossover search (Hz): a tenth of a hertz to the 5 kHz Nyquist limit
F_LOW_HZ = 0.1
GRID_POINTS = 4000
AXES = ("x", "y")
LOOPS = ("normal", "tangent")


# ------------------------------------------------------------------ margins of any loop
def _bisect(fun: Callable[[float], float], lo: float, hi: float, iterations: int = 60) -> float:
    """A root of fun between lo and hi (fun changes sign there), by bisection on log frequency."""
    flo = fun(lo)
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        fm = fun(mid)
        if (fm < 0.0) == (flo < 0.0):
            lo, flo = mid, fm
        else:
            hi = mid
    return math.sqrt(lo * hi)


def _phase_crossings(loop: Callable[[np.ndarray], np.ndarray], f: np.ndarray, L: np.ndarray,
                     f_high_hz: float) -> List[Tuple[float, float]]:
    """(frequency, |L|) where L passes the negative real axis (f_high_hz included when L < 0 there)."""
    def one(x: float) -> complex:
        return complex(np.asarray(loop(np.array([x])), dtype=complex)[0])

    out: List[Tuple[float, float]] = []
    im = L.imag
    for i in np.flatnonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (L.real[:-1] + L.real[1:] < 0.0)):
        fp = _bisect(lambda x: one(x).imag, f[i], f[i + 1])
        value = one(fp)
        if value.real < 0.0:
            out.append((fp, abs(value)))
    end = one(f_high_hz)
    if end.real < 0.0 and abs(end.imag) <= 1e-9 * abs(end):
        out.append((f_high_hz, abs(end)))
    return out


def loop_margins(loop: Callable[[np.ndarray], np.ndarray], f_high_hz: float, f_low_hz: float = F_LOW_HZ,
                 points: int = GRID_POINTS,
                 stable_with_gain: Optional[Callable[[float], bool]] = None) -> Dict[str, float]:
    """Gain and phase margins of a loop L given by its frequency response ``loop(f_hz)`` (complex,
    vectorised) over [f_low_hz, f_high_hz]. Crossings are found on a log grid of ``points``
    frequencies and refined by bisection; f_high_hz itself (a discrete loop's Nyquist frequency,
    where L is real) counts as a phase crossover when L is negative there.

    - phase_margin_deg: 180 deg + the phase of L at the gain crossover (|L| = 1), the phase
      unwrapped from f_low_hz (where it is taken in (-360, 0] deg), so a loop whose phase has
      turned past -360 deg reads below -180 deg; the least over the crossovers (inf without one),
      and crossover_hz its frequency (nan without one);
    - gain_margin_db: by how much the loop gain may rise before the loop goes unstable, 20 log10
      of 1 / |L| at a phase crossover (phase_crossover_hz, nan without one; inf when there is none);
      gain_margin_low_db: by how much it may fall (-inf when it may fall to zero).

    The loop gain K at which a closed-loop pole reaches the unit circle is 1 / |L| at a phase
    crossover, so the stable gains are intervals between those values. ``stable_with_gain(K)``
    says whether the loop is stable with its gain times K; with it, the margins are the ends of
    the interval that holds K = 1, and for a loop unstable as it is, gain_margin_db is the
    (negative) dB to the top of the nearest stable interval below (-inf when there is none) and
    gain_margin_low_db is nan. Without it the loop is taken to be stable as it is."""
    if not 0.0 < f_low_hz < f_high_hz:
        raise ValueError(f"f_low_hz = {f_low_hz!r}, f_high_hz = {f_high_hz!r}: need 0 < f_low_hz < f_high_hz")
    f = np.geomspace(f_low_hz, f_high_hz, int(points))
    L = np.asarray(loop(f), dtype=complex)

    def one(x: float) -> complex:
        return complex(np.asarray(loop(np.array([x])), dtype=complex)[0])

    out = {"gain_margin_db": math.inf, "gain_margin_low_db": -math.inf, "phase_margin_deg": math.inf,
           "crossover_hz": math.nan, "phase_crossover_hz": math.nan}
    # the phase, unwrapped along the grid from its low end
    phase = np.unwrap(np.angle(L))
    phase -= 2.0 * math.pi * math.ceil(phase[0] / (2.0 * math.pi))
    mag = np.log(np.abs(L))
    for i in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        fc = _bisect(lambda x: math.log(abs(one(x))), f[i], f[i + 1])
        # the crossover's phase: the grid's unwrapped phase at f[i], moved by the wrapped step from f[i]
        step = np.angle(one(fc) / L[i])
        pm = 180.0 + math.degrees(phase[i] + step)
        if pm < out["phase_margin_deg"]:
            out["phase_margin_deg"], out["crossover_hz"] = pm, fc
    crossings = _phase_crossings(loop, f, L, f_high_hz)
    critical = sorted(1.0 / r for _, r in crossings)  # loop gains at which a pole reaches the unit circle
    freq_of = {1.0 / r: fp for fp, r in crossings}
    above = [k for k in critical if k > 1.0]
    below = [k for k in critical if k < 1.0]
    if stable_with_gain is None or stable_with_gain(1.0):
        if above:
            out["gain_margin_db"], out["phase_crossover_hz"] = 20.0 * math.log10(above[0]), freq_of[above[0]]
        if below:
            out["gain_margin_low_db"] = 20.0 * math.log10(below[-1])
        return out
    # unstable as it is: the nearest stable interval of lower gain, tested at its middle
    out["gain_margin_db"], out["gain_margin_low_db"] = -math.inf, math.nan
    edges = [0.0] + below + [1.0]
    for j in range(len(edges) - 2, -1, -1):
        lo, hi = edges[j], edges[j + 1]
        if hi == 1.0:
            continue  # the interval holding K = 1 is the unstable one
        mid = math.sqrt(lo * hi) if lo > 0.0 else 0.5 * hi
        if stable_with_gain(mid):
            out["gain_margin_db"], out["phase_crossover_hz"] = 20.0 * math.log10(hi), freq_of[hi]
            break
    return out


# ------------------------------------------------------------------ the axis loop as a discrete system
class _Slots:
    """Named slices of a state vector, laid out in the order they are added."""

    def __init__(self) -> None:
        self.size = 0
        self.index: Dict[str, slice] = {}

    def add(self, name: str, width: int = 1) -> None:
        self.index[name] = slice(self.size, self.size + width)
        self.size += width


def _axis_system(controller: ControllerConfig, plant: PlantConfig, axis: int, normal: bool,
                 disturbance: bool) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of one linearised axis loop broken at the command: x[m+1] = A x + B u_in,
    u_out = C x + D u_in, one sample of kernels/loop.py (the reference at rest, r = 0); with
    ``disturbance`` B and D have a second column, a disturbance at the drive input (V) as
    PlantConfig.disturbance_level enters (after the drive's lag). State 0 is the motor position."""
    ts = K.TAU_S
    k, tau = plant.k[axis], plant.tau[axis]
    decay = math.exp(-ts / tau)
    delay = plant.delay_samples
    cee_delay = plant.cee_delay_samples
    wd = plant.drive_bandwidth
    drive_decay = math.exp(-wd * ts) if wd > 0.0 else 0.0
    drive_mean = (1.0 - drive_decay) / (wd * ts) if wd > 0.0 else 0.0
    filtered = plant.velocity_filter_bandwidth > 0.0
    alpha_v = 1.0 - math.exp(-plant.velocity_filter_bandwidth * ts)
    alpha_e = 1.0 - math.exp(-controller.eps_filter_bandwidth * ts)
    k_nom, tau_nom = controller.k_nominal[axis], controller.tau_nominal[axis]
    a, b = controller.a[axis], controller.b[axis]
    kappa, c = controller.kappa[axis], controller.c[axis]
    c_ve, c_pe = ((a + b) * tau_nom - 1.0) / k_nom, a * b * tau_nom / k_nom
    vg = controller.kind == "vg-ccc"
    gamma = controller.effective_gamma if normal else 0.0
    gcp, gcd = (controller.gc_p, controller.gc_d) if (vg and normal) else (0.0, 0.0)

    # only the states this loop uses: one that nothing drives would hold still, a pole at z = 1
    uses_cee = normal and (gamma > 0.0 or gcp > 0.0 or gcd > 0.0)
    cee_delay = cee_delay if uses_cee else 0
    s = _Slots()
    for name, used in (("p", True), ("v", True), ("ud", wd > 0.0), ("p_prev", filtered), ("vf", filtered),
                       ("eps_prev", uses_cee), ("epsd", uses_cee), ("q", True), ("dhat", c > 0.0)):
        s.add(name, 1 if used else 0)
    s.add("ubuf", delay)  # u[m-1] .. u[m-delay]
    s.add("ebuf", cee_delay)  # eps[m-1] .. eps[m-cee_delay]
    s.add("edbuf", cee_delay)
    ix = s.index

    def step(x: np.ndarray, u_in: float, d_in: float = 0.0) -> Tuple[np.ndarray, float]:
        # an unused state reads 0 and is never written
        g = {n: (x[sl] if sl.stop > sl.start else np.zeros(1)) for n, sl in ix.items()}
        p, v = g["p"][0], g["v"][0]
        vf = g["vf"][0] + alpha_v * ((p - g["p_prev"][0]) / ts - g["vf"][0])
        v_meas = vf if filtered else v
        eps = -p if normal else 0.0  # r - p along the normal; no normal error in the tangent loop
        epsd = g["epsd"][0] + alpha_e * ((eps - g["eps_prev"][0]) / ts - g["epsd"][0])
        eps_c = g["ebuf"][cee_delay - 1] if cee_delay else eps
        epsd_c = g["edbuf"][cee_delay - 1] if cee_delay else epsd
        pe = -p + gamma * eps_c
        ve = -v_meas + gamma * epsd_c
        sigma = ve + a * pe + b * g["q"][0]
        u_out = c_ve * ve + c_pe * pe + kappa * sigma - g["dhat"][0] + gcp * eps_c + gcd * epsd_c
        ua = g["ubuf"][delay - 1] if delay else u_in
        if wd > 0.0:
            ub = ua + (g["ud"][0] - ua) * drive_mean
            ud = ua + (g["ud"][0] - ua) * drive_decay
        else:
            ub = ud = ua
        v_ss = k * (ub + d_in)
        nxt = np.zeros_like(x)
        for name, value in (("p", p + v_ss * ts + tau * (v - v_ss) * (1.0 - decay)), ("v", v_ss + (v - v_ss) * decay),
                            ("ud", ud), ("p_prev", p), ("vf", vf), ("eps_prev", eps), ("epsd", epsd),
                            ("q", g["q"][0] + ts * (-b * g["q"][0] + sigma)), ("dhat", g["dhat"][0] - ts * c * sigma)):
            nxt[ix[name]] = value  # an empty slice for an unused state
        if delay:
            nxt[ix["ubuf"]] = np.concatenate([[u_in], g["ubuf"][:-1]])
        if cee_delay:
            nxt[ix["ebuf"]] = np.concatenate([[eps], g["ebuf"][:-1]])
            nxt[ix["edbuf"]] = np.concatenate([[epsd], g["edbuf"][:-1]])
        return nxt, u_out

    # the step is linear: its matrices are its responses to unit states and a unit input
    n = s.size
    A = np.zeros((n, n))
    C = np.zeros((1, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        A[:, j], C[0, j] = step(e, 0.0)
    Bcol, D = step(np.zeros(n), 1.0)
    if not disturbance:
        return A, Bcol.reshape(n, 1), C, np.array([[D]])
    Bd, Dd = step(np.zeros(n), 0.0, 1.0)
    return A, np.column_stack([Bcol, Bd]), C, np.array([[D, Dd]])


def frequency_response(system: Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                       f_hz: np.ndarray) -> np.ndarray:
    """L(e^{j 2 pi f tau_s}) = -(C (zI - A)^-1 B + D) of a loop broken at the command (complex)."""
    A, B, C, D = system[0], system[1][:, :1], system[2], system[3][:, :1]
    z = np.exp(2j * math.pi * np.asarray(f_hz, dtype=float) * K.TAU_S)
    eye = np.eye(A.shape[0])
    x = np.linalg.solve(z[:, None, None] * eye - A, np.broadcast_to(B, (z.size,) + B.shape))
    return -((C @ x)[:, 0, 0] + D[0, 0])


def closed_loop_radius(system: Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], gain: float = 1.0) -> float:
    """The largest |pole| of the loop closed with the loop gain times ``gain`` (< 1: stable)."""
    A, B, C, D = system[0], system[1][:, :1], system[2], system[3][:, :1]
    if abs(D[0, 0]) > 0.0:
        raise ValueError("the loop has a direct feedthrough; closed_loop_radius needs D = 0")
    return float(np.max(np.abs(np.linalg.eigvals(A + gain * (B @ C)))))


def axis_loop(controller: ControllerConfig, plant: PlantConfig, axis: str = "x", loop: str = "normal",
              disturbance_input: bool = False) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The linearised loop of one axis ("x" or "y"), on the path's ``normal`` or ``tangent``, as the
    discrete system (A, B, C, D) broken at the command (see the module docstring; with
    ``disturbance_input`` B and D have a second column, a disturbance at the drive input)."""
    if axis not in AXES:
        raise ValueError(f"axis = {axis!r} is not one of 'x', 'y'")
    if loop not in LOOPS:
        raise ValueError(f"loop = {loop!r} is not one of 'normal', 'tangent'")
    return _axis_system(controller, plant, AXES.index(axis), loop == "normal", bool(disturbance_input))


def _one_loop(controller: ControllerConfig, plant: PlantConfig, axis: str, loop: str) -> Dict[str, float]:
    system = axis_loop(controller, plant, axis, loop)
    out = loop_margins(lambda f: frequency_response(system, f), 0.5 / K.TAU_S,
                       stable_with_gain=lambda gain: closed_loop_radius(system, gain) < 1.0)
    radius = closed_loop_radius(system)
    out["closed_loop_radius"] = radius
    out["stable"] = bool(radius < 1.0)
    return out


@functools.lru_cache(maxsize=512)
def axis_margins(controller: ControllerConfig, plant: PlantConfig) -> Dict[str, Dict[str, Dict[str, float]]]:
    """The margins of every linearised axis loop of a gain setting on a plant:
    {axis: {"normal" | "tangent": {gain_margin_db, gain_margin_low_db, phase_margin_deg,
    crossover_hz, phase_crossover_hz, closed_loop_radius, stable}}} for axis "x" and "y"
    (dB, deg, Hz; see the module docstring for what the loops hold). Remembered per setting:
    treat the result as read only."""
    if not isinstance(controller, ControllerConfig) or not isinstance(plant, PlantConfig):
        raise ValueError(f"controller = {controller!r}, plant = {plant!r} must be a ControllerConfig and a PlantConfig")
    return {axis: {loop: _one_loop(controller, plant, axis, loop) for loop in LOOPS} for axis in AXES}


def margin_summary(margins: Dict[str, Dict[str, Dict[str, float]]]) -> Dict[str, float]:
    """The worst of axis_margins' loops as report columns: gain_margin_db (the least over the loops),
    phase_margin_deg (the least) and crossover_hz (the crossover of the loop with that phase margin)."""
    loops = [m for per_axis in margins.values() for m in per_axis.values()]
    worst_phase = min(loops, key=lambda m: m["phase_margin_deg"])
    return {"gain_margin_db": float(min(m["gain_margin_db"] for m in loops)),
            "phase_margin_deg": float(worst_phase["phase_margin_deg"]),
            "crossover_hz": float(worst_phase["crossover_hz"])}


def cut_plant(plant: PlantConfig, model: CuttingModel, feed: float, direction: Optional[float] = None) -> PlantConfig:
    """The plant as the axis loops see it in the cut (sim/cutting.py, a fixed spindle): the load
    U_i(v) = level_i (v_t / v_nom)^e T_i, linearised at v_t = ``feed`` = v_nom (mm/s), adds the slope
    c_i = e level_i T_i^2 / v_nom (V s/mm) to tau x'' + x' = k u, so tau' = tau / (1 + k c),
    k' = k / (1 + k c) per axis. ``direction`` (rad) is the path's (T = (cos, sin)); None: each
    axis fed along itself (T_i^2 = 1, its tangent loop, the most damping). The cross terms
    e level_i T_i T_j / v_nom of a slanted path are left out; a follows-feed model (e = 0) gives
    the plant itself. Use it as ``axis_margins(controller, cut_plant(...))``."""
    if not isinstance(model, CuttingModel):
        raise ValueError(f"model = {model!r} must be a CuttingModel (sim.cutting.cutting_model)")
    if not (math.isfinite(feed) and feed > 0.0):
        raise ValueError(f"feed = {feed!r} mm/s must be in (0, inf): the operating feed v_nom")
    share = (1.0, 1.0) if direction is None else (math.cos(direction) ** 2, math.sin(direction) ** 2)
    level = model.level(plant)
    slope = [model.feed_exponent * level[i] * share[i] / feed for i in range(2)]
    factor = [1.0 + plant.k[i] * slope[i] for i in range(2)]
    return plant.replace(k=tuple(plant.k[i] / factor[i] for i in range(2)),
                         tau=tuple(plant.tau[i] / factor[i] for i in range(2)))
