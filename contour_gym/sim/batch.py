"""A batch of closed-loop stages in Python terms: build the kernel's arrays, run, read metrics.

>>> from contour_gym import contours
>>> from contour_gym.sim.batch import StageSpec, Batch
>>> batch = Batch([StageSpec(contours.make("circle", radius=10.0))])
>>> batch.run()                                 # one pass after the start ramp
>>> batch.metrics()[0]["contour_error_ave"]     # mm
"""
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from ..contours import Contour
from .bounds import leaf_table
from .config import ControllerConfig, FeedConfig, PlantConfig, plant_preset
from ..kernels import layout as K
from ..kernels.loop import advance_parallel, advance_serial
from .thread_choice import ThreadChoice
from .metrics import metrics_from_accumulators


@dataclass(frozen=True)
class StageSpec:
    """One stage: its contour (a contours.Contour), feed, plant, controller and noise seed."""

    contour: Any
    feed: FeedConfig = field(default_factory=FeedConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.plant, str):
            object.__setattr__(self, "plant", plant_preset(self.plant))
        if not self.contour.closed and self.feed.revolutions > 1.0:
            raise ValueError(
                f"revolutions = {self.feed.revolutions!r} is outside the allowed range (0, 1] for an open contour"
            )


def pack_rows(rows: Sequence[np.ndarray]) -> np.ndarray:
    """Stack rows of different lengths into one zero-padded float64 array."""
    width = max(len(r) for r in rows)
    out = np.zeros((len(rows), width))
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def _put_row(arr: np.ndarray, index: int, row: np.ndarray) -> np.ndarray:
    """Write a row into a zero-padded array, widening the array when the row is longer."""
    if len(row) > arr.shape[1]:
        wider = np.zeros((arr.shape[0], len(row)))
        wider[:, : arr.shape[1]] = arr
        arr = wider
    arr[index] = 0.0
    arr[index, : len(row)] = row
    return arr


def metric_contour(contour: Contour) -> Contour:
    """The path the loop measures the contour error against: a blended toolpath's programmed
    path (what the drawing asks for), the contour itself otherwise."""
    return getattr(contour, "programmed", contour)


_LEAF_CACHE: Dict[bytes, np.ndarray] = {}


def leaf_table_cached(contour: Contour) -> np.ndarray:
    """leaf_table of a contour, remembered by its packed row (resets often redraw the same ones)."""
    key = contour.packed().tobytes()
    table = _LEAF_CACHE.get(key)
    if table is None:
        if len(_LEAF_CACHE) > 256:
            _LEAF_CACHE.clear()
        table = _LEAF_CACHE[key] = leaf_table(contour)
    return table


_SCALE_CACHE: Dict[bytes, float] = {}


def speed_scale_cached(contour: Contour) -> float:
    """contour.speed_scale() (mm/rad), remembered by the packed row like leaf_table_cached."""
    key = contour.packed().tobytes()
    scale = _SCALE_CACHE.get(key)
    if scale is None:
        if len(_SCALE_CACHE) > 256:
            _SCALE_CACHE.clear()
        scale = _SCALE_CACHE[key] = float(contour.speed_scale())
    return scale


_PLANT_ROWS: Dict[int, Any] = {}


def plant_row_cached(plant: PlantConfig) -> np.ndarray:
    """plant.pack(), remembered for that very object (a frozen PlantConfig; a fixed env resets onto
    the same one every episode, and packing discretizes the structural modes, about 0.2 ms)."""
    entry = _PLANT_ROWS.get(id(plant))
    if entry is None or entry[0] is not plant:  # the entry holds its plant, so its id is not reused
        if len(_PLANT_ROWS) > 256:
            _PLANT_ROWS.clear()
        entry = _PLANT_ROWS[id(plant)] = (plant, plant.pack())
    return entry[1]


def controller_row(spec: "StageSpec") -> np.ndarray:
    """The controller's kernel row for this stage's contour (the Newton h floor scales with it)."""
    return spec.controller.pack(speed_scale_cached(spec.contour))


def seed_state(seed: int) -> np.uint64:
    """The noise generator's start state for a seed, through numpy's SeedSequence."""
    return np.random.SeedSequence(seed).generate_state(1, dtype=np.uint64)[0]


class Batch:
    """B stages advanced together by the jitted loop; arrays are public for the env layer.

    ``parallel=None`` (auto) advances more than 4 stages with whichever of the parallel and the
    serial kernel has been faster lately (thread_choice: a busy core can make the parallel one
    the slower); True or False fixes the kernel.
    """

    def __init__(self, specs: Sequence[StageSpec], parallel: Optional[bool] = None) -> None:
        if len(specs) == 0:
            raise ValueError("specs = [] must hold at least one StageSpec")
        self.specs = list(specs)
        self.parallel = parallel
        self.thread_choice = ThreadChoice()
        self.G = pack_rows([s.contour.packed() for s in self.specs])
        self.GL = pack_rows([leaf_table_cached(metric_contour(s.contour)) for s in self.specs])
        self.F = pack_rows([s.feed.pack() for s in self.specs])
        self.P = np.stack([s.plant.pack() for s in self.specs])
        self.C = np.stack([controller_row(s) for s in self.specs])
        self.S = np.zeros((len(self.specs), K.NS))
        self.A = np.zeros((len(self.specs), K.NA))
        self.rng = np.zeros(len(self.specs), dtype=np.uint64)
        self._no_log = np.zeros((len(self.specs), 0, K.NL))
        self.reset()

    def set_stage(self, index: int, spec: StageSpec, seed: Optional[int] = None) -> None:
        """Give stage ``index`` a new spec (contour, feed, plant, controller) and reset it."""
        self.specs[index] = spec
        self.G = _put_row(self.G, index, spec.contour.packed())
        self.GL = _put_row(self.GL, index, leaf_table_cached(metric_contour(spec.contour)))
        self.F = _put_row(self.F, index, spec.feed.pack())
        self.P[index] = plant_row_cached(spec.plant)
        self.C[index] = controller_row(spec)
        self.reset(index, seed)

    @property
    def size(self) -> int:
        return len(self.specs)

    def reset(self, index: Optional[int] = None, seed: Optional[int] = None) -> None:
        """Put stage ``index`` (all when None) at rest on its contour's start point."""
        indices = range(self.size) if index is None else [index]
        for b in indices:
            spec = self.specs[b]
            theta0 = spec.feed.theta0
            x0, y0 = spec.contour.point(theta0)
            self.S[b] = 0.0
            for col in (K.S_POS, K.S_TABLE):  # motor and table at rest on the start point
                self.S[b, col] = x0
                self.S[b, col + 1] = y0
            for col in (K.S_THETA_HAT, K.S_THETA_HAT_MON, K.S_THETA_STAR, K.S_THETA_REF):
                self.S[b, col] = theta0
            self.S[b, K.S_M_END] = spec.feed.n_samples
            self.A[b] = 0.0
            self.rng[b] = seed_state(spec.seed if seed is None else seed)

    def advance(self, n: int, log_every: int = 0) -> Optional[np.ndarray]:
        """Advance every running stage by n samples, none past the end of its run (S_M_END, set by
        reset to the feed's length; zero it to run on); returns the log (B, rows, NL) when log_every > 0."""
        log = self.log_array(n, log_every)
        args = (int(n), self.G, self.GL, self.F, self.P, self.C, self.S, self.A, self.rng, log, int(log_every))
        if not self.serial:
            if self.parallel is None:
                self.thread_choice.run(lambda: advance_parallel(*args), lambda: advance_serial(*args), n * self.size)
            else:
                advance_parallel(*args)
        else:
            advance_serial(*args)
        return log if log_every > 0 else None

    @property
    def serial(self) -> bool:
        """Whether advance runs the serial kernel on the calling thread: always with parallel False,
        never with True, and for at most 4 stages when automatic (None)."""
        return (self.parallel is None and self.size <= 4) or (self.parallel is not None and not self.parallel)

    def log_array(self, n: int, log_every: int) -> np.ndarray:
        """The log advance fills for n samples logged every log_every (B, rows, NL), NaN where no row
        is written; an empty one without logging."""
        if log_every > 0:
            return np.full((self.size, -(-n // log_every), K.NL), np.nan)
        return self._no_log

    def run(self, log_every: int = 0) -> Optional[np.ndarray]:
        """Run every stage to the end of its feed; with log_every > 0 returns the log (B, rows, NL)."""
        n_each = np.array([s.feed.n_samples for s in self.specs], dtype=float)
        self.S[:, K.S_M_END] = n_each  # a shorter run stops at its own end
        return self.advance(int(n_each.max()), log_every)

    @property
    def status(self) -> np.ndarray:
        return self.S[:, K.S_STATUS].astype(int)

    def metrics(self) -> List[Dict[str, float]]:
        """Run metrics of every stage (mm, V); see metrics.py for the definitions."""
        return [metrics_from_accumulators(self.A[b], self.S[b]) for b in range(self.size)]
