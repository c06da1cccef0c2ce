"""Which reading of the paper's Newton CEE each reproduced figure uses (issue 22).

The paper's text leaves the discrete CEE open in three places, and two readings of them
are kept (docs/reproduction.md, "Two readings of the CEE"):

- the **controller** reading, the defaults of NewtonConfig that every controller, env and
  agent runs: the warm start theta_hat(m-1) + theta_dot tau_s (NOTES.md's reconstruction
  of Fig. 2) and a full Newton step (beta = 1). On the simulated circles it finds the foot
  point to round-off from N = 2, so Fig. 11 is flat at round-off and Fig. 12's factors are
  ratios against round-off (x1e5). Fig. 12 compares it with Koren-Lo, the estimate of the
  VG-CCC baseline.
- the **paper** reading, for Fig. 11 and Fig. 12, the algorithm as the paper states it:
  Remark 3's plain warm start theta_hat(m-1), a fixed step fraction beta < 1 per iteration
  (the damped, discrete form of the law (8), whose error shrinks by (1 - beta) per
  iteration, Remark 2's (13)), none of the project's cusp guards (on a circle the window
  never binds; the second start from the reference parameter would replace the
  iterations' result whenever it ends farther than the reference point, which hides how
  the error falls with N), and Remark 1's tangent-line estimate as Fig. 12's static CEE.
  It reproduces Fig. 11's shape
  (delta_ave near zero from N = 5, delta_max still falling to N = 10) and Fig. 12's factors
  within x10 of x37 / x81. beta is chosen by benchmarks/studies/cee_reading.py's rule on
  the bench preset and written below by its ``--write``; rerun it when the bench changes.

Fig. 13-17 keep the controller reading: they compare controllers as they run.
"""
from dataclasses import asdict, dataclass, replace
from typing import Any, Dict

from ..sim.config import CEES, WARM_STARTS, NewtonConfig
from ..validation import check_choice, check_range


@dataclass(frozen=True)
class CeeReading:
    """A reading of the paper's CEE: the Newton warm start and step fraction (NewtonConfig's
    ``warm_start``, ``step_fraction``) and the static CEE a figure compares it with."""

    name: str
    warm_start: str
    step_fraction: float
    static_cee: str
    guards: bool = True  # the project's cusp guards (NewtonConfig's window_mm, dual_start); False: none
    why: str = ""

    def __post_init__(self) -> None:
        check_choice("warm_start", self.warm_start, WARM_STARTS)
        object.__setattr__(self, "step_fraction",
                           check_range("step_fraction", self.step_fraction, 0.0, 1.0, low_open=True))
        check_choice("static_cee", self.static_cee, [c for c in CEES if c not in ("none", "newton")])

    def newton(self, **changes: Any) -> NewtonConfig:
        """NewtonConfig with this reading's warm start, step fraction and guards (without them,
        window_mm = 0 and dual_start = False: the plain algorithm); other fields as given or default."""
        fields: Dict[str, Any] = {"warm_start": self.warm_start, "step_fraction": self.step_fraction}
        if not self.guards:
            fields.update(window_mm=0.0, dual_start=False)
        fields.update(changes)
        return NewtonConfig(**fields)

    def replace(self, **changes: Any) -> "CeeReading":
        return replace(self, **changes)

    def as_dict(self) -> Dict[str, Any]:
        return asdict(self)


CONTROLLER = CeeReading(
    "controller", NewtonConfig().warm_start, NewtonConfig().step_fraction, "koren",
    "the controller's defaults (warm start theta_hat(m-1) + theta_dot tau_s, full Newton step); "
    "static CEE: Koren-Lo, VG-CCC's estimate")

# written by benchmarks/studies/cee_reading.py --write; do not edit by hand
# reading begins
PAPER_STEP_FRACTION = 0.64
# reading ends

PAPER = CeeReading(
    "paper", "previous", PAPER_STEP_FRACTION, "tangent", False,
    "the paper's plain algorithm: Remark 3's warm start theta_hat(m-1), a damped step beta per iteration "
    "(the discrete law (8)), no cusp guards; Remark 1's tangent-line static CEE; beta by "
    "benchmarks/studies/cee_reading.py on the bench")

#: the reading each figure of `reproduce` uses
FIGURE_READINGS: Dict[str, CeeReading] = {"fig11": PAPER, "fig12": PAPER, "fig13": CONTROLLER, "astroid": CONTROLLER}
