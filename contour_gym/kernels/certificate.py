"""The exact contour error at 10 kHz without a search over the leaves at every sample.

exact_contour_error_pair (estimators.py) refines three starts and then every leaf whose
bounding circle passes closer to the position than the best distance so far: about 2.3 us
of an astroid sample's 2.8. Between two samples the position moves a few um, so most of
that search proves again what the last one proved. A certificate keeps the proof:

after a full search from position c, with the foot in leaf H (the leaves whose parameter
interval holds it; [ta, tb] their union), LB = min over the other leaves i of
|c - centre_i| - radius_i, a lower bound of the distance from c to any point of those
leaves. The distance to a set is 1-Lipschitz in the position, so from any later position p
every point of those leaves is at least LB - |p - c| away. So when the local refinement of
the previous foot gives a foot still in [ta, tb] at distance d with d <= LB - |p - c|, no
other leaf holds a strictly nearer point, and d is what the full search would find there
(which, in the foot's own leaf, trusts the local refinement as the full search does). The
true position q gets the same test with |q - c|, its refinement starting from p's foot as
in the full search. When a test fails (the foot nears another leaf, or has moved far from
c), the full search runs and leaves a new certificate; a foot on a cusp (r' = 0: no leaf
exempt) leaves none. A circle keeps its closed form.

The certificate lives in the stage's state row (layout S_CERT: cx, cy, LB, ta, tb); LB <= 0
means none (a reset zeroes it).
"""
import numpy as np

from .estimators import _home, _local_foot, exact_contour_error_pair
from .geometry import G_KIND, G_P0, G_PERIOD, KIND_CIRCLE
from .jit import njit_leaf

CERT_X = 0
CERT_Y = 1
CERT_LB = 2
CERT_TA = 3
CERT_TB = 4
NCERT = 5


@njit_leaf
def _new_certificate(leaves, px, py, home, cert):
    """The certificate of a full search from p whose foot is at ``home`` (-1: on a cusp, none)."""
    if home < 0.0:
        cert[CERT_LB] = -1.0
        return
    lb = np.inf
    ta = np.inf
    tb = -np.inf
    for i in range(int(leaves[0])):
        j = 1 + 5 * i
        if leaves[j] <= home <= leaves[j + 1]:
            ta = min(ta, leaves[j])
            tb = max(tb, leaves[j + 1])
            continue
        dx = px - leaves[j + 2]
        dy = py - leaves[j + 3]
        lb = min(lb, np.sqrt(dx * dx + dy * dy) - leaves[j + 4])
    cert[CERT_X] = px
    cert[CERT_Y] = py
    cert[CERT_LB] = lb if ta <= tb else -1.0
    cert[CERT_TA] = ta
    cert[CERT_TB] = tb


@njit_leaf
def certified_contour_error_pair(g, leaves, px, py, tx, ty, theta_star_prev, theta_ref, theta_hint, cert):
    """exact_contour_error_pair's (d_p, theta_p, d_t, theta_t), through the certificate ``cert``
    (a view of the stage's S_CERT columns, updated in place) when it holds (module docstring)."""
    if int(g[G_KIND]) == KIND_CIRCLE:
        rp = abs(np.sqrt(px * px + py * py) - g[G_P0])
        rt = abs(np.sqrt(tx * tx + ty * ty) - g[G_P0])
        return rp, theta_ref, rt, theta_ref
    # the rest out of line, so that the circle's closed form above is inlined into the loop
    return _certified_search(g, leaves, px, py, tx, ty, theta_star_prev, theta_ref, theta_hint, cert)


@njit_leaf
def _certified_search(g, leaves, px, py, tx, ty, theta_star_prev, theta_ref, theta_hint, cert):
    """certified_contour_error_pair of every kind but the circle."""
    lb = cert[CERT_LB]
    if lb > 0.0:
        period = g[G_PERIOD]
        ddx = px - cert[CERT_X]
        ddy = py - cert[CERT_Y]
        t_p, d_p = _local_foot(g, px, py, theta_star_prev, period)
        home = _home(g, t_p)
        if cert[CERT_TA] <= home <= cert[CERT_TB] and d_p <= lb - np.sqrt(ddx * ddx + ddy * ddy):
            t_t, d_t = _local_foot(g, tx, ty, t_p, period)
            home_t = _home(g, t_t)
            qx = tx - cert[CERT_X]
            qy = ty - cert[CERT_Y]
            if cert[CERT_TA] <= home_t <= cert[CERT_TB] and d_t <= lb - np.sqrt(qx * qx + qy * qy):
                return d_p, t_p, d_t, t_t
    d_p, t_p, d_t, t_t = exact_contour_error_pair(g, leaves, px, py, tx, ty, theta_star_prev, theta_ref, theta_hint)
    _new_certificate(leaves, px, py, _home(g, t_p), cert)
    return d_p, t_p, d_t, t_t
