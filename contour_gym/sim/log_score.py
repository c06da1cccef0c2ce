"""Scoring a recorded machine log against a contour or a G-code program (mm, s; um in reports).

A log is CSV text with a header. Its time and position columns are found by name: the
first of TIME_NAMES, X_NAMES and Y_NAMES present (case-insensitive), or the three names
given as ``columns``. Standard input is read once, whole, before parsing.

Registration (``register``): a recorded log is often offset and turned against the
program's coordinates (work offsets, a fixture). The rigid fit (rotation about the origin,
then offset) that minimises the sum of squared exact distances to the path is found by
Gauss-Newton on those distances (point-to-line: each point's residual is its exact distance,
its gradient the unit normal from its closest point), each step halved until the sum falls,
with a closest-point Kabsch step (ICP) where Gauss-Newton finds no descent. ICP alone
converges linearly and slowly where the path lets points slide along it (it stopped at its
200-iteration cap 9 % short of a -0.0100 rad rotation); Gauss-Newton converges in a few
iterations. The fit is converged when a step moves no log point by more than STEP_TOL_MM
(1e-9 mm), or no step lowers the sum; it reports its iterations, its last step (mm) and
whether it converged, and ``score`` warns when it did not.
"""
import io
import math
import os
import sys
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from ..contours import Contour

TIME_NAMES = ("t", "time", "time_s", "t_s", "timestamp")
X_NAMES = ("x", "x_mm", "pos_x", "x_pos")
Y_NAMES = ("y", "y_mm", "pos_y", "y_pos")


def read_text(source: str) -> Tuple[str, str]:
    """(text, label) of a log path, or of standard input for "-" or /dev/stdin (read once)."""
    if source in ("-", "/dev/stdin"):
        return sys.stdin.read(), "standard input"
    if os.path.isdir(source):
        raise ValueError(f"log {source!r} is a folder, not a CSV file")
    if not os.path.isfile(source):
        raise ValueError(f"log {source!r} does not exist")
    try:
        with open(source) as fh:
            return fh.read(), source
    except OSError as exc:  # a failed read names no file: name it
        raise OSError(exc.errno, exc.strerror, source) from exc


def _pick(header, wanted: Sequence[str], what: str, label: str) -> int:
    lower = [h.lower() for h in header]
    for name in wanted:
        if name.lower() in lower:
            return lower.index(name.lower())
    raise ValueError(f"{label}: the header {header} has no {what} column (one of {', '.join(wanted)}); "
                     f"name the columns with --columns T,X,Y")


def parse_log(text: str, label: str, columns: Optional[Sequence[str]] = None) -> Tuple[np.ndarray, np.ndarray]:
    """(t (n,) s, xy (n, 2) mm) of a CSV log's text."""
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise ValueError(f"{label}: empty; a CSV with a header naming time, x and y columns is needed")
    header = [h.strip() for h in lines[0].split(",")]
    if columns is not None:
        if len(columns) != 3:
            raise ValueError(f"--columns {','.join(columns)} must name three columns: time, x, y")
        idx = [_pick(header, [c], c, label) for c in columns]
    else:
        idx = [_pick(header, names, what, label) for names, what in
               ((TIME_NAMES, "time"), (X_NAMES, "x"), (Y_NAMES, "y"))]
    body = "\n".join(lines[1:]).strip()
    if not body:
        raise ValueError(f"{label}: the header has no data rows under it")
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2, usecols=idx)
    except ValueError as exc:
        raise ValueError(f"{label}: a row is not numbers in the columns {[header[i] for i in idx]} ({exc})") from None
    t, x, y = data[:, 0], data[:, 1], data[:, 2]
    if not (np.isfinite(t).all() and np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError(f"{label}: time, x and y must all be finite numbers")
    if np.any(np.diff(t) < 0):
        raise ValueError(f"{label}: time must not decrease (row {int(np.argmax(np.diff(t) < 0)) + 2})")
    return t, np.column_stack([x, y])


#: a fit whose step moves no log point by more than this (mm) is converged
STEP_TOL_MM = 1e-9
#: the iteration cap of register_rigid (Gauss-Newton needs about ten on a log of a path)
MAX_ITERATIONS = 200


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _residuals(contour: Contour, moved: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distances (n,), unit normals (n, 2), closest points (n, 2)) of the moved log."""
    theta, dist = contour.closest(moved)
    theta, dist = np.atleast_1d(theta), np.atleast_1d(dist)
    foot = contour.point(theta).reshape(-1, 2)
    e = moved - foot
    norm = np.hypot(e[:, 0], e[:, 1])
    tangent = contour.derivative(theta).reshape(-1, 2)
    n_path = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    n_path /= np.maximum(np.hypot(n_path[:, 0], n_path[:, 1]), 1e-300)[:, None]
    on = norm <= 1e-12 * (1.0 + np.abs(moved).max())
    normal = np.where(on[:, None], n_path, e / np.where(on, 1.0, norm)[:, None])
    return np.where(on, 0.0, norm), normal, foot


def register_rigid(contour: Contour, xy: np.ndarray, iterations: Optional[int] = None) -> Dict:
    """The rigid motion (rotation about the origin, then offset; mm, rad) that brings the log
    onto the path (module docstring): {rotation_rad, offset_x_mm, offset_y_mm, matrix,
    offset, iterations, final_step_mm, converged, rms_distance_mm}; at most ``iterations``
    (default MAX_ITERATIONS) iterations. On a path that a rotation about the origin maps onto
    itself (a circle centred there) the log does not fix the rotation: the fit's is then the
    least-squares one of the log's noise."""
    iterations = MAX_ITERATIONS if iterations is None else iterations
    if isinstance(iterations, bool) or not isinstance(iterations, int) or not 1 <= iterations <= 100_000:
        raise ValueError(f"iterations = {iterations!r} must be an integer in [1, 100000]")
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    angle, d = 0.0, np.zeros(2)

    def cost(a, off):
        return float(np.sum(np.atleast_1d(contour.distance(xy @ _rotation(a).T + off)) ** 2))

    current = cost(angle, d)
    step = math.inf
    converged = False
    done = 0
    for done in range(1, iterations + 1):
        R = _rotation(angle)
        rotated = xy @ R.T
        moved = rotated + d
        dist, normal, foot = _residuals(contour, moved)
        # Gauss-Newton on the distances: d_i + n_i . (perp(R x_i) da + dd)
        J = np.column_stack([normal[:, 1] * rotated[:, 0] - normal[:, 0] * rotated[:, 1], normal])
        delta = np.linalg.lstsq(J, -dist, rcond=None)[0]
        accepted = None
        scale = 1.0
        for _ in range(30):  # halve until the sum of squared distances falls
            a_try, d_try = angle + scale * delta[0], d + scale * delta[1:]
            c_try = cost(a_try, d_try)
            if c_try < current:
                accepted = (a_try, d_try, c_try)
                break
            scale *= 0.5
        if accepted is None:  # no Gauss-Newton descent: a closest-point Kabsch step (ICP)
            mx, my = xy.mean(axis=0), foot.mean(axis=0)
            U, _, Vt = np.linalg.svd((xy - mx).T @ (foot - my))
            sign = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
            R_k = Vt.T @ np.diag([1.0, sign]) @ U.T
            a_try = math.atan2(R_k[1, 0], R_k[0, 0])
            d_try = my - mx @ R_k.T
            c_try = cost(a_try, d_try)
            if c_try < current:
                accepted = (a_try, d_try, c_try)
        if accepted is None:  # no step lowers the sum: a minimum, to the distances' precision
            step = 0.0
            converged = True
            break
        a_new, d_new, current = accepted
        step = float(np.abs(xy @ _rotation(a_new).T + d_new - moved).max())
        angle, d = a_new, d_new
        if step <= STEP_TOL_MM:
            converged = True
            break
    R = _rotation(angle)
    return {"rotation_rad": float(angle), "offset_x_mm": float(d[0]), "offset_y_mm": float(d[1]),
            "matrix": R, "offset": d, "iterations": int(done), "final_step_mm": float(step),
            "converged": bool(converged), "rms_distance_mm": float(math.sqrt(current / max(len(xy), 1)))}


def registration_record(fit: Dict) -> Dict:
    """score.json's "registration": the fit and its convergence (and a warning if it did not)."""
    out = {k: fit[k] for k in ("rotation_rad", "offset_x_mm", "offset_y_mm", "iterations", "final_step_mm",
                               "converged", "rms_distance_mm")}
    if not fit["converged"]:
        out["warning"] = registration_warning(fit)
    return out


def registration_warning(fit: Dict) -> str:
    return (f"the registration stopped unconverged after {fit['iterations']} iterations (its last step moved a "
            f"point {fit['final_step_mm']:.3g} mm, more than {STEP_TOL_MM:g} mm): the rotation and offset, and the "
            "metrics after them, may be off; check the log's columns and units, or that it follows this path")


def apply_rigid(fit: Dict, xy: np.ndarray) -> np.ndarray:
    return xy @ fit["matrix"].T + fit["offset"]
