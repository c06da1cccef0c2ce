"""Path deviation: the two-sided (Hausdorff) distance between the traced and the programmed path (mm).

eps* looks one way, from each traced point to its nearest point of the programmed path, so a
corner or a cusp the stage turns back from before its tip costs nothing: every traced point
stays near *some* part of the path. A machinist's gauge looks both ways: the part is wrong
where the tool went where it should not, and where it did not go where it should. So:

    traced side      d_T(s) = distance from the traced point at arc length s of the traced
                     path to the programmed path (its vertices: the samples; exact)
    programmed side  d_P(sigma) = distance from the programmed point at arc length sigma to
                     the traced path, taken as the polyline through the samples (segments,
                     not points: a 10 kHz trace is dense, but a trace that stops, or the
                     sparse log of a slow run, must not read as a gap)

    path_deviation_max   max(max d_T, max d_P), the Hausdorff distance of the two paths
    path_deviation_mean  the mean of both profiles over arc length,
                         (int d_T ds + int d_P dsigma) / (length traced + length programmed)

The programmed side is sampled every ``spacing_mm`` of arc length (10 um by default) and at
every break of the path (corners, cusps), halved wherever d_P bends from the chord between two
samples by more than 1e-3 of its mean (a cut corner's kinks), and the largest local maxima are
refined by a golden section search; d_P is 1-Lipschitz in arc length, so any sampled maximum is within spacing/2
of the true one, and refined ones to round-off. The traced side is read at the samples: between
two samples the trace moves at most its speed times 0.1 ms (19 um at the paper's top feed),
and a chord of that length sags under 0.01 um from a 5 mm radius.
"""
import math
from typing import Dict, Optional, Tuple

import numpy as np
from numba import njit

from ..contours import Contour
from ..contours.distance import segment_distance2

SPACING_MM = 0.01  # arc length between the first samples of the programmed side (refined where d_P bends)
REFINED_PEAKS = 8  # local maxima of d_P refined by golden section
_GOLDEN_STEPS = 48  # brackets shrink by 0.618 each: 48 steps take a 10 um bracket below 1e-14 mm
_TABLE_PER_SAMPLE = 2  # fine parameter steps per sample of the arc-length table
LINEAR_TOL = 1e-3  # d_P may bend this fraction of its mean from the chord between two samples before they split
_REFINE_ROUNDS = 20  # halvings at most: 5 um down to 5 pm


# ------------------------------------------------------------------ distance to a polyline, on a grid
@njit(cache=True)
def _grid(xy, cell):
    """Bucket the polyline's segments by the grid cell of their midpoint, keeping only the cells that
    hold one: (origin x, y, ncx, ncy, the cells' keys iy ncx + ix sorted, their starts into the
    segment order (CSR), the segment order, half the longest segment)."""
    n = xy.shape[0] - 1
    mx = np.empty(n)
    my = np.empty(n)
    half = 0.0
    for i in range(n):
        mx[i] = 0.5 * (xy[i, 0] + xy[i + 1, 0])
        my[i] = 0.5 * (xy[i, 1] + xy[i + 1, 1])
        half = max(half, 0.5 * math.hypot(xy[i + 1, 0] - xy[i, 0], xy[i + 1, 1] - xy[i, 1]))
    x0 = mx.min()
    y0 = my.min()
    ncx = int((mx.max() - x0) / cell) + 1
    ncy = int((my.max() - y0) / cell) + 1
    key = np.empty(n, dtype=np.int64)
    for i in range(n):
        key[i] = int((my[i] - y0) / cell) * ncx + int((mx[i] - x0) / cell)
    order = np.argsort(key, kind="mergesort")
    sorted_keys = key[order]
    cells = np.empty(n, dtype=np.int64)
    start = np.empty(n + 1, dtype=np.int64)
    m = 0
    for k in range(n):
        if k == 0 or sorted_keys[k] != sorted_keys[k - 1]:
            cells[m] = sorted_keys[k]
            start[m] = k
            m += 1
    start[m] = n
    return x0, y0, ncx, ncy, cells[:m].copy(), start[:m + 1].copy(), order, half


@njit(cache=True)
def _scan_cell(px, py, xy, order, cells, start, c, best):
    k = np.searchsorted(cells, c)
    if k < cells.size and cells[k] == c:
        for j in range(start[k], start[k + 1]):
            i = order[j]
            d = math.sqrt(segment_distance2(px, py, xy[i, 0], xy[i, 1], xy[i + 1, 0], xy[i + 1, 1]))
            if d < best:
                best = d
    return best


@njit(cache=True)
def polyline_distance_kernel(q, xy, x0, y0, cell, ncx, ncy, cells, start, order, half, out):
    """out[j] = the distance (mm) from q[j] to the polyline through xy (segments, in order), over
    the grid of _grid: a ring search stopping once no unscanned cell can hold a closer segment (a
    segment lies within half the longest of its midpoint)."""
    for j in range(q.shape[0]):
        px = q[j, 0]
        py = q[j, 1]
        cx = int(math.floor((px - x0) / cell))
        cy = int(math.floor((py - y0) / cell))
        best = np.inf
        # rings of cells around (cx, cy), clipped to the grid; none before the grid's first
        r0 = max(0, -cx, cx - ncx + 1, -cy, cy - ncy + 1)
        r_end = max(abs(cx), abs(cx - ncx + 1), abs(cy), abs(cy - ncy + 1))
        for r in range(r0, r_end + 1):
            i_lo = max(cx - r, 0)
            i_hi = min(cx + r, ncx - 1)
            for row in (cy - r, cy + r):
                if 0 <= row < ncy and (row == cy - r or r > 0):
                    for i in range(i_lo, i_hi + 1):
                        best = _scan_cell(px, py, xy, order, cells, start, row * ncx + i, best)
            for col in (cx - r, cx + r):
                if 0 <= col < ncx and (col == cx - r or r > 0):
                    for jj in range(max(cy - r + 1, 0), min(cy + r - 1, ncy - 1) + 1):
                        best = _scan_cell(px, py, xy, order, cells, start, jj * ncx + col, best)
            # every unscanned midpoint is over r cells away, so its segment over r cell - half
            if best <= r * cell - half:
                break
        out[j] = best


def _cell_size(xy: np.ndarray) -> float:
    """A grid cell of four mean segments (a stage at rest adds segments of length 0, so not the
    median), and no more than about 64 cells per segment over the bounding box (so a point far
    from the trace searches a bounded number of rings)."""
    n = max(xy.shape[0] - 1, 1)
    mean_seg = float(np.hypot(*np.diff(xy, axis=0).T).sum()) / n
    span = xy.max(axis=0) - xy.min(axis=0)
    area_cell = math.sqrt(max(float(span[0] * span[1]), 1e-12) / (64.0 * n))
    return max(4.0 * mean_seg, area_cell, 1e-6 * (float(span.max()) + 1e-3))


class Polyline:
    """A polyline through (m, 2) vertices (mm) with its segments bucketed once, for distance queries."""

    def __init__(self, xy: np.ndarray) -> None:
        xy = np.ascontiguousarray(np.asarray(xy, dtype=np.float64))
        if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 1:
            raise ValueError(f"xy must have shape (m, 2) with m >= 1, got {xy.shape}")
        if not np.isfinite(xy).all():
            raise ValueError("xy must be finite (mm)")
        if xy.shape[0] == 1:  # one point: a segment of length 0
            xy = np.vstack([xy, xy])
        self.xy = xy
        self.cell = _cell_size(xy)
        self._grid = _grid(xy, self.cell)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """The distance (mm) from each (n, 2) point to the polyline."""
        q = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        if not np.isfinite(q).all():
            raise ValueError("points must be finite (mm)")
        x0, y0, ncx, ncy, cells, start, order, half = self._grid
        out = np.empty(q.shape[0])
        polyline_distance_kernel(q, self.xy, x0, y0, self.cell, ncx, ncy, cells, start, order, half, out)
        return out


def polyline_distance(points: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The distance (mm) from each of the (n, 2) points to the polyline through the (m, 2) vertices xy."""
    return Polyline(xy).distance(points)


# ------------------------------------------------------------------ the programmed side, sampled
def _samples(contour: Contour, lo: float, hi: float, spacing: float) -> Tuple[np.ndarray, np.ndarray]:
    """Parameters (rad) over [lo, hi] about ``spacing`` mm of arc length apart, every break of the
    path within included, and the arc length (mm) at each."""
    period = contour.period
    turn = math.floor(lo / period)
    breaks = np.concatenate([contour._breaks() + period * k for k in range(turn, int(math.ceil(hi / period)) + 1)])
    knots = np.unique(np.concatenate([[lo, hi], breaks[(breaks > lo) & (breaks < hi)]]))
    thetas, arcs, s0 = [], [], 0.0
    for a, b in zip(knots[:-1], knots[1:]):
        fine = np.linspace(a, b, 65)
        speed = np.hypot(*contour.derivative(fine).T)
        rough = float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(fine)))
        m = max(2, int(math.ceil(rough / spacing)) * _TABLE_PER_SAMPLE + 1)
        fine = np.linspace(a, b, m)
        speed = np.hypot(*contour.derivative(fine).T)
        s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(fine))])
        n = max(1, int(math.ceil(s[-1] / spacing)))
        want = np.linspace(0.0, s[-1], n + 1)
        theta = np.interp(want, s, fine)
        theta[0], theta[-1] = a, b
        thetas.append(theta[:-1])
        arcs.append(s0 + want[:-1])
        s0 += s[-1]
    thetas.append([knots[-1]])
    arcs.append([s0])
    return np.concatenate(thetas), np.concatenate(arcs)


def _refined(contour: Contour, traced: Polyline, theta: np.ndarray, arc: np.ndarray,
             d: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The samples with midpoints added, round by round, wherever d_P bends away from the chord
    between two samples by more than LINEAR_TOL of its mean: the kinks of a cut corner's profile
    get samples of their own, so the trapezoid's mean holds there too."""
    tol = max(LINEAR_TOL * float(d.mean()), 1e-12)
    candidates = np.arange(len(theta) - 1)  # intervals [i, i + 1] to test
    for _ in range(_REFINE_ROUNDS):
        mid_t = 0.5 * (theta[candidates] + theta[candidates + 1])
        keep = mid_t > theta[candidates]  # a bracket round-off cannot split stays
        candidates, mid_t = candidates[keep], mid_t[keep]
        if candidates.size == 0:
            break
        d_mid = traced.distance(contour.point(mid_t))
        bent = np.abs(d_mid - 0.5 * (d[candidates] + d[candidates + 1])) > tol
        if not bent.any():
            break
        at = candidates[bent]
        theta = np.insert(theta, at + 1, mid_t[bent])
        arc = np.insert(arc, at + 1, 0.5 * (arc[at] + arc[at + 1]))
        d = np.insert(d, at + 1, d_mid[bent])
        # the split intervals move: interval at[k] is now at[k] + k, and its halves are that and the next
        shifted = at + np.arange(at.size)
        candidates = np.concatenate([shifted, shifted + 1])
        candidates.sort()
    return theta, arc, d


def _refine_peaks(contour: Contour, traced: Polyline, theta: np.ndarray, d: np.ndarray) -> float:
    """The largest of the sampled d_P's local maxima after a golden-section search of each bracket."""
    interior = np.flatnonzero((d[1:-1] >= d[:-2]) & (d[1:-1] >= d[2:])) + 1
    peaks = np.concatenate([interior, [0, len(d) - 1]])
    peaks = peaks[np.argsort(d[peaks])[::-1][:REFINED_PEAKS]]
    lo = theta[np.maximum(peaks - 1, 0)]
    hi = theta[np.minimum(peaks + 1, len(d) - 1)]
    best = float(d.max())
    ratio = (math.sqrt(5.0) - 1.0) / 2.0

    def f(t):
        return traced.distance(contour.point(t))

    x1 = hi - ratio * (hi - lo)
    x2 = lo + ratio * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(_GOLDEN_STEPS):
        best = max(best, float(f1.max()), float(f2.max()))
        left = f1 > f2  # the maximum lies in [lo, x2]: x2 becomes the end, x1 the inner right point
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x1n = np.where(left, hi - ratio * (hi - lo), x2)
        x2n = np.where(left, x1, lo + ratio * (hi - lo))
        fn = f(np.where(left, x1n, x2n))
        f1, f2 = np.where(left, fn, f2), np.where(left, f1, fn)
        x1, x2 = x1n, x2n
    return max(best, float(f1.max()), float(f2.max()))


def path_deviation(contour: Contour, traced_xy: np.ndarray, theta_range: Optional[Tuple[float, float]] = None,
                   traced_distance: Optional[np.ndarray] = None, spacing_mm: float = SPACING_MM) -> Dict[str, float]:
    """The two-sided distance between the traced path (the (n, 2) positions in order, mm) and the
    programmed ``contour`` over ``theta_range`` (rad, unwrapped; None: one whole pass), in mm:
    path_deviation_max, path_deviation_mean (module docstring), and the one-sided parts
    traced_to_path_max / _mean (d_T) and path_to_traced_max / _mean (d_P), each mean over its own
    arc length. ``traced_distance`` gives d_T at the samples when it is known (the kernel's exact
    contour error of the true position), else it is computed (contour.distance)."""
    xy = np.asarray(traced_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 1:
        raise ValueError(f"traced_xy must have shape (n, 2) with n >= 1, got {xy.shape}")
    if not np.isfinite(xy).all():
        raise ValueError("traced_xy must be finite (mm): a diverged run's samples after its stop are not a path")
    if not 0.0 < spacing_mm <= 1.0:
        raise ValueError(f"spacing_mm = {spacing_mm!r} is outside the allowed range (0, 1] mm")
    lo, hi = (0.0, contour.period) if theta_range is None else (float(theta_range[0]), float(theta_range[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"theta_range = {theta_range!r} must be finite and increasing (rad)")
    if not contour.closed:
        lo, hi = max(lo, 0.0), min(hi, contour.period)
        if not lo < hi:
            raise ValueError(f"theta_range = {theta_range!r} lies outside the open contour's [0, {contour.period:g}] rad")
    d_t = contour.distance(xy) if traced_distance is None else np.asarray(traced_distance, dtype=np.float64)
    if d_t.shape != (xy.shape[0],):
        raise ValueError(f"traced_distance must have one value per traced point ({xy.shape[0]}), got {d_t.shape}")
    seg = np.hypot(*np.diff(xy, axis=0).T)
    traced_length = float(seg.sum())
    traced_integral = float(np.sum(0.5 * (d_t[1:] + d_t[:-1]) * seg))
    theta, arc = _samples(contour, lo, hi, spacing_mm)
    traced = Polyline(xy)
    theta, arc, d_p = _refined(contour, traced, theta, arc, traced.distance(contour.point(theta)))
    programmed_length = float(arc[-1])
    programmed_integral = float(np.sum(0.5 * (d_p[1:] + d_p[:-1]) * np.diff(arc)))
    p_max = _refine_peaks(contour, traced, theta, d_p)
    t_max = float(d_t.max())
    total = traced_length + programmed_length
    return {
        "path_deviation_max": max(t_max, p_max),
        "path_deviation_mean": (traced_integral + programmed_integral) / total if total > 0.0 else t_max,
        "traced_to_path_max": t_max,
        "traced_to_path_mean": traced_integral / traced_length if traced_length > 0.0 else float(d_t.mean()),
        "path_to_traced_max": p_max,
        "path_to_traced_mean": programmed_integral / programmed_length if programmed_length > 0.0 else p_max,
    }
