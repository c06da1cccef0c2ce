"""Scoring a recorded machine log against a contour or a G-code program (mm, s; um in reports).

A log is CSV text with a header. Its time and position columns are found by name: the
first of TIME_NAMES, X_NAMES and Y_NAMES present (case-insensitive), or the three names
given as ``columns``. Standard input is read once, whole, before parsing.

Registration (``register``): a recorded log is often offset and turned against the
program's coordinates (work offsets, a fixture). The rigid fit (rotation about the origin,
then offset) that minimises the squared exact distances to the path is found by iterating
closest points and the Kabsch solution (ICP) until it moves less than 1e-12 mm.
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


def register_rigid(contour: Contour, xy: np.ndarray, iterations: int = 200) -> Dict[str, float]:
    """The rigid motion (rotation about the origin, then offset; mm, rad) that brings the log
    onto the path: ICP with the exact closest points (module docstring)."""
    R = np.eye(2)
    d = np.zeros(2)
    for _ in range(iterations):
        moved = xy @ R.T + d
        theta, _ = contour.closest(moved)
        target = contour.point(theta)
        # Kabsch: the rotation and offset that best map the log's points onto their feet
        mx, my = xy.mean(axis=0), target.mean(axis=0)
        H = (xy - mx).T @ (target - my)
        U, _, Vt = np.linalg.svd(H)
        sign = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
        R_new = Vt.T @ np.diag([1.0, sign]) @ U.T
        d_new = my - mx @ R_new.T
        step = np.abs(xy @ R_new.T + d_new - moved).max()
        R, d = R_new, d_new
        if step < 1e-12:
            break
    return {"rotation_rad": float(math.atan2(R[1, 0], R[0, 0])), "offset_x_mm": float(d[0]),
            "offset_y_mm": float(d[1]), "matrix": R, "offset": d}


def apply_rigid(fit: Dict, xy: np.ndarray) -> np.ndarray:
    return xy @ fit["matrix"].T + fit["offset"]
