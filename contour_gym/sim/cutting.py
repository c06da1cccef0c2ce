"""A cutting load from a mechanistic end-milling force model, as V at each axis's drive input.

The force (the specific-cutting-force form of the mean cutting force, e.g. Altintas,
"Manufacturing Automation", ch. 2, and the milling formulas of the tool makers' handbooks):

    phi_s = arccos(1 - 2 a_e / D)                  engagement angle (rad; pi for a slot, a_e = D)
    h_m   = f_z (1 - cos phi_s) / phi_s            mean chip thickness over the arc (mm)
          = 2 f_z a_e / (D phi_s)
    k_c   = k_c1 (h_m / 1 mm)^(-m_c)               specific cutting force (Kienzle, N/mm^2)
    z_e   = z phi_s / (2 pi)                       mean number of teeth in the cut
    F     = k_c a_p h_m z_e = k_c a_p a_e f_z z / (pi D)     mean cutting force (N)

(F times the cutting speed is k_c times the removal rate a_p a_e v_f: the spindle's power.)
The model takes F as the force opposing the feed, a simplification: the resultant of a real
cut also has a component normal to the path (its side set by up or down milling) and a
once-per-tooth ripple, both left out.

The spindle (``spindle``): "follows-feed" (the default, today's model) holds F while the tool
is engaged, at the given feed per tooth (a spindle whose speed follows the feed), so the
slow-downs of the plan and its corner stops do not lower it. "fixed" is the usual case, an S
word: the spindle turns at a fixed n, so the feed per tooth f_z = v_f / (n z) follows the tool's
actual feed velocity v_f relative to the workpiece, and F = k_c a_p h_m z_e with k_c ~ h_m^(-m_c)
and h_m ~ f_z gives F proportional to v_f^(1 - m_c):

    F(v_f) = F (max(v_f, 0) / v_nom)^e,   e = 1 - m_c            (feed_exponent)

with F the force at the given f_z, which the programmed feed v_nom (mm/s) gives at that n. The
cut then adds a velocity-dependent force, process damping dF/dv = e F / v_nom at v_nom; the
Kienzle tables' m_c of 0.15-0.35 (MATERIALS: 0.18-0.30) give e = 0.65-0.85. On the axis
tau x'' + x' = k u a drive-input load U(v) with slope c = dU/dv makes tau x'' + (1 + k c) x' =
k u - ..., the plant tau' = tau / (1 + k c), k' = k / (1 + k c) in the cut (sim/margins.py's
cut_plant). v_nom: a program's pass, the highest speed its feed plan reaches while engaged (its
programmed F times the override wherever the plan cruises in the cut: pass_feed); a named curve,
its mean path speed omega L / (2 pi) at the steady rate (curve_feed; exact on a circle).

The conversion to the drive input: the axis model tau x'' + x' = k u (the paper's (31)-(32),
k in m/(V s) here, tau in s) moves a mass m (kg, the axis's moving mass with the motor's and
the screw's inertia reflected to it); a force F on it accelerates it by F / m, which the
drive input u_F = F tau / (m k) (V) does too. On the paper's stage (k = 28.2 and 41.8
mm/(V s), tau = 0.11 and 0.17 s) and m = 20 kg, 1 V is 5.1 N on x and 4.9 N on y, and the
10 V rail about 50 N: a small engraving-size stage, cutting with small tools and light cuts.
The defaults (a 3 mm two-flute end mill, f_z = 0.01 mm, a_p = 1 mm, a_e = 1 mm) give
aluminium about 1.1 V per axis, inside the 0.3-3 V the bench's load studies used; a model
whose load reaches the drive's rail on either axis is refused.
"""
import math
from dataclasses import asdict, dataclass
from typing import Any, Dict, Mapping, Tuple, Union

import numpy as np

from ..kernels.layout import MAX_CUT_WINDOWS, TAU_S
from ..validation import check_choice, check_int, check_pair, check_range, check_time_windows

#: name -> (k_c1 N/mm^2 at h = 1 mm, m_c, the range of k_c1 the handbooks give, what it stands for):
#: representative values of the Kienzle tables (tool makers' milling handbooks, e.g. Sandvik
#: Coromant's k_c1 by ISO material group; Tschaetsch, "Applied Machining Technology"), not a
#: measurement; the range is the spread between alloys and tables
MATERIALS: Dict[str, Tuple[float, float, Tuple[float, float], str]] = {
    "aluminium": (700.0, 0.25, (500.0, 900.0), "wrought aluminium alloys (6061, 7075; ISO N)"),
    "brass": (780.0, 0.18, (600.0, 900.0), "free-cutting brass (CuZn39Pb3, CuZn40Pb2)"),
    "mild steel": (1500.0, 0.25, (1400.0, 1800.0), "low-carbon steel (S235, C15, AISI 1018; ISO P)"),
    "stainless steel": (2000.0, 0.21, (1800.0, 2400.0), "austenitic stainless (304, 316; ISO M)"),
    "wood/mdf": (30.0, 0.30, (15.0, 60.0), "hardwood, MDF"),
    "plastic": (100.0, 0.20, (50.0, 200.0), "acrylic (PMMA), POM, nylon"),
}
#: other names a material may be given by
ALIASES = {"aluminum": "aluminium", "steel": "mild steel", "stainless": "stainless steel", "wood": "wood/mdf",
           "mdf": "wood/mdf"}

#: the model's parameters: default, allowed range (low open where the low end is 0), unit, meaning
PARAMETERS: Dict[str, Tuple[float, Tuple[float, float], str, str]] = {
    "f_z": (0.01, (0.0, 0.5), "mm", "feed per tooth"),
    "a_p": (1.0, (0.0, 20.0), "mm", "axial depth of cut"),
    "a_e": (1.0, (0.0, 50.0), "mm", "radial engagement (at most the diameter: a_e = diameter is a slot)"),
    "diameter": (3.0, (0.1, 50.0), "mm", "tool diameter"),
    "flutes": (2, (1, 12), "-", "number of teeth"),
    "k_c1": (MATERIALS["aluminium"][0], (0.0, 5000.0), "N/mm^2", "specific cutting force at h = 1 mm"),
    "m_c": (MATERIALS["aluminium"][1], (0.0, 0.6), "-", "Kienzle exponent"),
    "mass": (20.0, (5.0, 40.0), "kg", "moving mass of each axis (a pair, or one for both)"),
}
#: ``spindle``: the force follows the feed velocity (fixed) or not (follows-feed, the default)
SPINDLES = ("follows-feed", "fixed")


@dataclass(frozen=True)
class CuttingModel:
    """The end-milling force model of the module docstring (mm, N, kg); see :func:`cutting_model`."""

    material: str = "aluminium"
    f_z: float = PARAMETERS["f_z"][0]
    a_p: float = PARAMETERS["a_p"][0]
    a_e: float = PARAMETERS["a_e"][0]
    diameter: float = PARAMETERS["diameter"][0]
    flutes: int = PARAMETERS["flutes"][0]
    k_c1: float = PARAMETERS["k_c1"][0]
    m_c: float = PARAMETERS["m_c"][0]
    mass: Tuple[float, float] = (PARAMETERS["mass"][0], PARAMETERS["mass"][0])
    spindle: str = SPINDLES[0]

    def __post_init__(self) -> None:
        check_choice("cutting_load.spindle", self.spindle, SPINDLES)
        for name in ("f_z", "a_p", "a_e", "k_c1"):
            low, high = PARAMETERS[name][1]
            object.__setattr__(self, name, check_range(f"cutting_load.{name}", getattr(self, name), low, high,
                                                       low_open=True))
        low, high = PARAMETERS["diameter"][1]
        object.__setattr__(self, "diameter", check_range("cutting_load.diameter", self.diameter, low, high))
        low, high = PARAMETERS["m_c"][1]
        object.__setattr__(self, "m_c", check_range("cutting_load.m_c", self.m_c, low, high))
        low, high = PARAMETERS["flutes"][1]
        object.__setattr__(self, "flutes", check_int("cutting_load.flutes", self.flutes, int(low), int(high)))
        low, high = PARAMETERS["mass"][1]
        object.__setattr__(self, "mass", check_pair("cutting_load.mass", self.mass, low, high))
        if self.a_e > self.diameter:
            raise ValueError(f"cutting_load.a_e = {self.a_e!r} mm must be in (0, {self.diameter!r}] mm: at most the "
                             f"tool diameter (a_e = diameter is a slot)")

    @property
    def engagement_angle(self) -> float:
        """phi_s (rad): the arc of the tool's turn each tooth cuts over."""
        return math.acos(1.0 - 2.0 * self.a_e / self.diameter)

    @property
    def mean_chip_thickness(self) -> float:
        """h_m (mm)."""
        return 2.0 * self.f_z * self.a_e / (self.diameter * self.engagement_angle)

    @property
    def specific_force(self) -> float:
        """k_c (N/mm^2) at the mean chip thickness."""
        return self.k_c1 * self.mean_chip_thickness ** (-self.m_c)

    @property
    def force(self) -> float:
        """F (N): the mean cutting force, taken as opposing the feed."""
        z_engaged = self.flutes * self.engagement_angle / (2.0 * math.pi)
        return self.specific_force * self.a_p * self.mean_chip_thickness * z_engaged

    @property
    def feed_exponent(self) -> float:
        """e (-): F goes as v_f^e, 1 - m_c with a fixed spindle speed, 0 (constant F) otherwise."""
        return 1.0 - self.m_c if self.spindle == "fixed" else 0.0

    def plant_changes(self, plant: Any, feed: float) -> Dict[str, Any]:
        """The PlantConfig fields of this load (cutting_level V, and with a fixed spindle
        cutting_exponent and cutting_feed, the nominal feed ``feed`` mm/s), windows left out."""
        changes: Dict[str, Any] = {"cutting_level": self.level(plant)}
        if self.feed_exponent > 0.0:
            changes.update(cutting_exponent=self.feed_exponent, cutting_feed=float(feed))
        return changes

    def level(self, plant: Any) -> Tuple[float, float]:
        """The load's magnitude at each axis's drive input (V): F tau / (m k), k in m/(V s), for
        the plant's (a PlantConfig's) true k (mm/(V s)) and tau (s). A magnitude that reaches
        the plant's u_max (the 10 V rail) on either axis is a ValueError."""
        out = []
        for ax, name in enumerate("xy"):
            u = self.force * plant.tau[ax] / (self.mass[ax] * plant.k[ax] * 1e-3)
            if u >= plant.u_max:
                raise ValueError(
                    f"cutting_load: the {self.material} cut's force {self.force:.4g} N (k_c {self.specific_force:.4g} "
                    f"N/mm^2, a_p {self.a_p:g} mm, a_e {self.a_e:g} mm, f_z {self.f_z:g} mm, {self.flutes} flutes, "
                    f"diameter {self.diameter:g} mm) is {u:.4g} V at the {name} axis's drive input (mass "
                    f"{self.mass[ax]:g} kg); the allowed load is [0, {plant.u_max:g}) V, below the drive's rail: "
                    f"lower a_p, a_e or f_z")
            out.append(float(u))
        return out[0], out[1]

    def describe(self) -> Dict[str, Any]:
        """The parameters, and the force and k_c they give (mm, N, N/mm^2, kg)."""
        d = asdict(self)
        d["mass"] = list(self.mass)
        if self.feed_exponent > 0.0:  # (a follows-feed model reports what it did before)
            d["feed_exponent"] = self.feed_exponent
        else:
            d.pop("spindle")
        d.update(force_n=self.force, k_c=self.specific_force, mean_chip_thickness=self.mean_chip_thickness)
        return d


def material_name(name: Any) -> str:
    """A material's table name (MATERIALS) from it or an alias, case-insensitive."""
    key = name.strip().lower() if isinstance(name, str) else name
    key = ALIASES.get(key, key)
    if key not in MATERIALS:
        raise ValueError(f"cutting_load material {name!r} is not one of {', '.join(repr(m) for m in MATERIALS)} "
                         f"(or {', '.join(repr(a) for a in ALIASES)})")
    return key


def cutting_model(spec: Union[str, Mapping, CuttingModel]) -> CuttingModel:
    """The model of a material name (its table values, the default cut), or of a dict of the
    model's parameters (PARAMETERS; "material" picks k_c1 and m_c, which the dict may also give)."""
    if isinstance(spec, CuttingModel):
        return spec
    if isinstance(spec, str):
        spec = {"material": spec}
    if not isinstance(spec, Mapping):
        raise ValueError(f"cutting_load = {spec!r} must be None, a material name ({', '.join(MATERIALS)}) or a dict "
                         f"of the model's parameters ({', '.join(['material'] + list(PARAMETERS))})")
    params = dict(spec)
    unknown = sorted(set(params) - set(PARAMETERS) - {"material", "spindle"})
    if unknown:
        raise ValueError(f"cutting_load parameter {unknown[0]!r} is not one of "
                         f"{', '.join(['material', 'spindle'] + list(PARAMETERS))}")
    material = material_name(params.pop("material", "aluminium"))
    k_c1, m_c, _, _ = MATERIALS[material]
    params.setdefault("k_c1", k_c1)
    params.setdefault("m_c", m_c)
    if isinstance(params.get("flutes"), float) and float(params["flutes"]).is_integer():
        params["flutes"] = int(params["flutes"])
    return CuttingModel(material=material, **params)


def check_cutting_windows(value: Any) -> Tuple[Tuple[float, float], ...]:
    """``cutting_windows`` as a tuple of (t_on s, t_off s), at most MAX_CUT_WINDOWS, each
    0 <= t_on < t_off <= 1e6 s; a ValueError names the window, the value and the range otherwise."""
    return check_time_windows("cutting_windows", value, MAX_CUT_WINDOWS)


def cutting_load_at(plant: Any, t: np.ndarray, d1x: np.ndarray, d1y: np.ndarray,
                    rate: Any = None) -> np.ndarray:
    """The cutting load (V, shape (2, n)) of a PlantConfig at the times t (s), where the
    reference's r' is (d1x, d1y) (mm/rad): -cutting_level_i r'_i / |r'| while a window holds t
    (t_on <= t < t_off) and |r'| > 0, zero otherwise (as kernels/loop.py applies it). With a
    fixed spindle (cutting_exponent e > 0) and the reference's parameter rate ``rate`` (rad/s)
    given, the level is times (max(|r'| rate, 0) / cutting_feed)^e: the stage at the reference's speed."""
    t = np.asarray(t, dtype=np.float64).ravel()
    on = np.zeros(len(t), dtype=bool)
    for t_on, t_off in plant.cutting_windows:
        on |= (t >= t_on) & (t < t_off)
    speed = np.hypot(d1x, d1y)
    on &= speed > 0.0
    safe = np.where(on, speed, 1.0)
    scale = 1.0
    if plant.cutting_exponent > 0.0 and rate is not None:
        scale = (np.maximum(speed * np.asarray(rate, dtype=np.float64), 0.0) / plant.cutting_feed) \
            ** plant.cutting_exponent
    return np.stack([np.where(on, -(plant.cutting_level[ax] * scale) * (d / safe), 0.0)
                     for ax, d in enumerate((d1x, d1y))])


def pass_feed(profile: Any, windows: Any) -> float:
    """A program pass's nominal feed v_nom (mm/s): the highest speed its feed profile (a
    FeedProfile) reaches at the kernel's samples inside the engagement windows (s): the
    programmed F times the override where the plan cruises in the cut. 0 without windows."""
    top = 0.0
    for t_on, t_off in windows:
        m = np.arange(math.ceil(t_on / TAU_S), math.ceil(t_off / TAU_S))
        if len(m):
            top = max(top, float(np.max(profile.state(m * TAU_S)[:, 1])))
    return top


def curve_feed(contour: Any, omega: float) -> float:
    """A named curve's nominal feed v_nom (mm/s) at the rate omega (rad/s): the mean path speed
    omega L / (2 pi) over a revolution (exact on a circle, whose speed is constant)."""
    return float(omega) * float(contour.length()) / (2.0 * math.pi)
