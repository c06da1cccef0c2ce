"""Corner blending: the path a controller follows rounds each corner of the programmed path
within a tolerance, so that r' and r'' stay continuous.

At every join of two pieces where r' or r'' jumps (a G1-G1 corner, a line meeting an arc,
an arc meeting an arc), both pieces are cut back by the same parameter length delta (the
same arc length, as theta is proportional to arc length on lines and arcs) and the gap is
bridged by the quintic polynomial in theta that matches position, r' and r'' of both
pieces at the cut points (a quintic Hermite blend). The blended path is therefore C2 in
theta, and its theta is the programmed path's outside the blends. delta is the largest
cut-back, at most BLEND_SHARE of either piece, whose blend stays within the tolerance of
the two programmed pieces (the largest deviation over BLEND_SAMPLES points, each distance
exact for a line or an arc, with DEVIATION_MARGIN to spare for the points in between), found
by proportional steps and bisection, then checked on CHECK_SAMPLES points (and shrunk until it passes). The distance to the whole programmed path is never larger, so the blend is
within the tolerance of the drawing. The blend's deviation also counts how far it passes
from the sharp corner point itself (LinuxCNC's G64 P is a tolerance on the corner): at a
90 degree corner that is sqrt(2) times its distance to the lines, at a sharp turn far more.

Joins that are not blended (``JOIN_KINDS``): a smooth join (r' and r'' continuous); a corner
turning within REVERSAL_DEG of a reversal, an exact stop (LinuxCNC makes any corner within
2 degrees of a reversal one: every blend point there lies on the lines, so the lines cannot
tell how early the blend turns back); a piece that asks to stop at its end (``stop_after``:
G4, G61); a join of tolerance 0 (sharp; the feed stops where r' jumps). Every join is
reported (``JoinReport``) with its turn, its kind, its tolerance and its measured deviation.
"""
import math
from typing import List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..kernels.geometry import PIECE_ARC, PIECE_LINE, PIECE_QUINTIC
from .pieces import Piece, piece_eval

BLEND_SHARE = 0.45       # of a piece's length each blend may take (two blends never meet)
BLEND_SAMPLES = 65       # points along a trial blend where its deviation is measured
CHECK_SAMPLES = 4097     # and along the chosen blend, which shrinks until it passes
DEVIATION_MARGIN = 0.98  # a trial blend must stay within this share of the tolerance
_BISECTIONS = 48         # the most trials of the cut-back search
SEARCH_CLOSE = 0.999     # a trial within this share of the limit ends the search
REVERSAL_DEG = 2.0       # deg: a corner turning more than 180 - REVERSAL_DEG is an exact stop
JOIN_KINDS = ("smooth", "blend", "sharp", "reversal", "stop")


class JoinReport(NamedTuple):
    """How the path passes one join of two programmed pieces (index: the piece before it)."""

    index: int
    theta: float        # rad, the join's parameter on the programmed path
    turn_deg: float     # deg, the angle between the tangents (0 straight on, 180 a reversal)
    kind: str           # one of JOIN_KINDS
    tolerance: float    # mm, the blend tolerance in force there
    deviation: float    # mm, the blend's deviation (distance to the pieces and to the corner), 0 unblended
    dwell: float        # s, the dwell of a stop (0 for an exact stop or no stop)

    @property
    def stops(self) -> bool:
        """Whether the feed comes to rest here: a reversal, a requested stop, a sharp r' jump."""
        return self.kind in ("reversal", "stop") or (self.kind == "sharp" and self.turn_deg > 0.0)


def quintic_piece(start: np.ndarray, end: np.ndarray, t0: float, t1: float) -> Piece:
    """The quintic on [t0, t1] with the given (x, y, x', y', x'', y'') rows at its ends."""
    h = t1 - t0
    coef = []
    for axis in (0, 1):
        p0, v0, a0 = start[axis], start[2 + axis] * h, start[4 + axis] * h * h
        p1, v1, a1 = end[axis], end[2 + axis] * h, end[4 + axis] * h * h
        d = p1 - p0
        c = [p0, v0, 0.5 * a0,
             10.0 * d - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1,
             -15.0 * d + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1,
             6.0 * d - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1]
        coef += [ck / h ** k for k, ck in enumerate(c)]  # from s = u / h to u
    return Piece(PIECE_QUINTIC, tuple(float(c) for c in coef), t0, t1)


def rebase(piece: Piece, t0: float) -> Piece:
    """The same line or arc starting at t0 (a later start: u is measured from it)."""
    c = list(piece.coef)
    shift = t0 - piece.t0
    if piece.kind == PIECE_LINE:
        c[0] += c[2] * shift
        c[1] += c[3] * shift
    elif piece.kind == PIECE_ARC:
        c[3] += c[4] * shift
    else:
        raise ValueError("a blend is never cut back")
    return Piece(piece.kind, tuple(c), t0, piece.t1)


def distance_to_piece(piece: Piece, points: np.ndarray) -> np.ndarray:
    """Exact distance (mm) from (n, 2) points to a programmed line or arc piece."""
    c = piece.coef
    if piece.kind == PIECE_LINE:
        h = piece.t1 - piece.t0
        a = np.array([c[0], c[1]])
        e = np.array([c[2], c[3]]) * h
        s = np.clip(((points - a) @ e) / (e @ e), 0.0, 1.0)
        return np.hypot(*(a + s[:, None] * e - points).T)
    centre, radius, phi0, w = np.array([c[0], c[1]]), c[2], c[3], c[4]
    sweep = w * (piece.t1 - piece.t0)
    rel = points - centre
    # the point's angle measured from the start in the arc's direction, in [0, 2 pi)
    ang = np.arctan2(rel[:, 1], rel[:, 0]) - phi0
    ang = np.mod(ang if sweep > 0 else -ang, 2.0 * math.pi)
    on_arc = np.abs(np.hypot(rel[:, 0], rel[:, 1]) - radius)
    ends = np.array([[c[0] + radius * math.cos(phi0), c[1] + radius * math.sin(phi0)],
                     [c[0] + radius * math.cos(phi0 + sweep), c[1] + radius * math.sin(phi0 + sweep)]])
    to_ends = np.min(np.hypot(points[:, None, 0] - ends[None, :, 0], points[:, None, 1] - ends[None, :, 1]), axis=1)
    return np.where(ang <= abs(sweep), on_arc, to_ends)


def join_jumps(a: Piece, b: Piece) -> Tuple[bool, bool]:
    """Whether r' and whether r'' jump where piece a ends and piece b begins (relative 1e-9)."""
    ea, eb = piece_eval(a, a.t1)[0], piece_eval(b, a.t1)[0]
    speed = math.hypot(ea[2], ea[3])
    return (math.hypot(ea[2] - eb[2], ea[3] - eb[3]) > 1e-9 * speed,
            math.hypot(ea[4] - eb[4], ea[5] - eb[5]) > 1e-9 * (math.hypot(ea[4], ea[5]) + speed))


def _trial(a: Piece, b: Piece, corner: float, delta: float, samples: int = BLEND_SAMPLES):
    start = piece_eval(a, corner - delta)[0]
    end = piece_eval(b, corner + delta)[0]
    blend = quintic_piece(start, end, corner - delta, corner + delta)
    pts = piece_eval(blend, np.linspace(blend.t0, blend.t1, samples))[:, :2]
    to_pieces = np.minimum(distance_to_piece(a, pts), distance_to_piece(b, pts)).max()
    tip = piece_eval(a, corner)[0][:2]  # the sharp corner point the blend replaces
    to_corner = np.hypot(pts[:, 0] - tip[0], pts[:, 1] - tip[1]).min()
    return blend, max(to_pieces, to_corner)


def turn_angle(a: Piece, b: Piece) -> float:
    """The angle (deg) between the tangents where piece a ends and piece b begins."""
    ta, tb = piece_eval(a, a.t1)[0][2:4], piece_eval(b, a.t1)[0][2:4]
    na, nb = math.hypot(*ta), math.hypot(*tb)
    if na == 0.0 or nb == 0.0:
        return 180.0
    cos = max(-1.0, min(1.0, float(ta @ tb) / (na * nb)))
    return math.degrees(math.acos(cos))


def _blend_join(a: Piece, programmed_a: Piece, b: Piece, tolerance: float) -> Tuple[Optional[Piece], float]:
    """The blend of the corner where a ends (its start perhaps cut back already) and b begins,
    within ``tolerance`` mm, and its deviation on the dense check; (None, 0) when it falls below
    the search's resolution."""
    corner = a.t1
    # each piece gives at most BLEND_SHARE of its programmed length
    most = BLEND_SHARE * min(programmed_a.t1 - programmed_a.t0, b.t1 - b.t0)
    limit = DEVIATION_MARGIN * tolerance
    blend, deviation = _trial(a, b, corner, most)
    if deviation > limit:
        # the largest cut-back within the limit: proportional steps (exact for two lines, whose
        # blend scales with its cut-back; near-exact for arcs), bisection where a step leaves
        # the bracket; done within SEARCH_CLOSE of the limit
        lo, hi, blend = 0.0, most, None
        guess = most * limit / deviation
        for _ in range(_BISECTIONS):
            trial, deviation = _trial(a, b, corner, guess)
            if deviation <= limit:
                lo, blend = guess, trial
                if deviation >= SEARCH_CLOSE * limit:
                    break
            else:
                hi = guess
            if hi - lo <= 1e-12 * most:
                break
            step = guess * limit / deviation if deviation > 0.0 else hi
            guess = step if lo < step < hi else 0.5 * (lo + hi)
    # the chosen blend, checked on a dense grid: a sharp turn can peak between the samples
    while blend is not None:
        dense = float(_trial(a, b, corner, blend.t1 - corner, CHECK_SAMPLES)[1])
        if dense <= limit:
            return blend, dense
        blend = _trial(a, b, corner, 0.9 * (blend.t1 - corner))[0] if blend.t1 - corner > 1e-12 else None
    return None, 0.0


def blend_corners(pieces: List[Piece], tolerance: float,
                  specs: Optional[Sequence[dict]] = None) -> Tuple[List[Piece], List[JoinReport]]:
    """The packed pieces with every non-smooth join blended within its tolerance (mm), and the
    report of every join. ``specs`` (the programmed piece dicts, pieces.py) may give a join its
    own ``tolerance`` (that of the piece before it) or ask for a stop there (``stop_after``)."""
    specs = specs if specs is not None else [{}] * len(pieces)
    out = [pieces[0]]
    joins: List[JoinReport] = []
    for i, (programmed_a, b) in enumerate(zip(pieces[:-1], pieces[1:])):
        a = out.pop()  # programmed_a, its start perhaps already cut back by the blend before
        corner = a.t1
        spec = specs[i]
        tol = spec.get("tolerance", tolerance)
        d1_jump, d2_jump = join_jumps(a, b)
        turn = turn_angle(programmed_a, b) if d1_jump else 0.0  # a tangent join turns by 0
        dwell = spec.get("stop_after")
        if dwell is not None:
            kind = "stop"
        elif not (d1_jump or d2_jump):
            kind = "smooth"
        elif turn > 180.0 - REVERSAL_DEG:
            kind = "reversal"
        else:
            kind = "sharp"
        blend, deviation = _blend_join(a, programmed_a, b, tol) if kind == "sharp" and tol > 0.0 else (None, 0.0)
        if blend is None:
            out += [a, b]
            joins.append(JoinReport(i, corner, turn, kind, tol, 0.0, dwell or 0.0))
            continue
        joins.append(JoinReport(i, corner, turn, "blend", tol, deviation, 0.0))
        out += [Piece(a.kind, a.coef, a.t0, blend.t0), blend, rebase(b, blend.t1)]
    return out, joins
