"""Feed-override changes within a run of a named curve: the planned feed a CNC runs (mm, s).

A CNC applies an operator's turn of the feed-override knob by re-planning the path speed
with its acceleration and jerk limits, so the change is an S-curve of constant-jerk phases,
the kind of segment the kernel's planned feed (kernels/feed_schedule._profile, FEED_PROFILE)
already runs. The plan here of ``passes`` passes of a named curve (a Contour, parameter
theta in rad):

- sigma = V theta (mm) with V = max |r'| (mm/rad, Contour.max_speed_per_rad), so the feed
  F = omega V (mm/s) is the curve's top XY speed at the parameter rate omega (rad/s), the
  env's convention (envs/options.make_feed: "feedrate is the contour's top speed");
- from rest, an S-curve to F (the start ramp; the metrics exclude it, as a rate feed's
  quintic ramp: ``ramp_time``), then F until the first change;
- each change (t_k s, r_k) starts at t_k and takes the speed to F r_k (r_k is the knob's
  setting, a share of the programmed F, not of the speed before) by the S-curve of
  contours/feed._transition: jerk +-J to the acceleration A (or less, for a small change),
  constant A, jerk back to zero; duration contours/feed.change_time(|dv|, A, J), that is
  |dv| / A + A / J when |dv| >= A^2 / J, else 2 sqrt(|dv| / J);
- after the last change the speed holds to the end of the passes (the run ends at full feed,
  as a rate feed without a stop does).

The limits A, J (default the planner's, contours/feed.DEFAULT_ACCEL and DEFAULT_JERK) bound
sigma's second and third time derivatives, hence the along-path part of the XY motion,
|r' theta_ddot| <= |sigma_ddot| and |r' theta_dddot| <= |sigma_dddot|, since |r'| <= V. The
curve's own terms at speed (r'' theta_dot^2, the centripetal acceleration) are those of a
rate feed at the same omega; a family's feasibility screen bounds the whole command.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Sequence, Tuple

from ..kernels.geometry import TWO_PI
from .base import Contour
from .feed import DEFAULT_ACCEL, DEFAULT_JERK, FeedProfile, _transition, change_time

#: the share of the programmed F an override may set (the planner's feeds stay positive; a
#: real knob's 0 % is a feed hold, a stop, not an override change)
RATIO_RANGE = (0.05, 2.0)


@dataclass(frozen=True)
class OverrideProfile(FeedProfile):
    """A FeedProfile of a named curve with override changes: ``changes`` lists each change's
    (start s, end s, ratio), ``feed_mm_s`` the programmed F (mm/s, at override 1)."""

    changes: Tuple[Tuple[float, float, float], ...] = ()
    feed_mm_s: float = 0.0

    def ratio_at(self, t: float) -> float:
        """The knob's setting (-) in force at time t (s): 1 before the first change starts."""
        ratio = 1.0
        for start, _, r in self.changes:
            if t >= start:
                ratio = r
        return ratio


def _checked_changes(changes: Sequence[Tuple[float, float]]) -> List[Tuple[float, float]]:
    from ..validation import check_range

    out = []
    for k, change in enumerate(changes):
        if len(change) != 2:
            raise ValueError(f"changes[{k}] = {change!r} must be a pair (time s, ratio)")
        t = check_range(f"changes[{k}] time", change[0], 0.0, 1e6)
        r = check_range(f"changes[{k}] ratio", change[1], *RATIO_RANGE)
        out.append((t, r))
    return out


def override_profile(contour: Contour, omega: float, passes: float, changes: Sequence[Tuple[float, float]] = (),
                     accel: float = DEFAULT_ACCEL, jerk: float = DEFAULT_JERK) -> OverrideProfile:
    """The planned feed of ``passes`` passes of ``contour`` at the parameter rate ``omega``
    (rad/s; F = omega max|r'| mm/s) with the override changes ``changes``: (time s, ratio)
    pairs, in order, each starting after the previous one (and the start ramp) has ended and
    ending before the passes do (module docstring); a ValueError names the change otherwise."""
    from ..validation import check_range

    if not isinstance(contour, Contour):
        raise ValueError(f"contour = {contour!r} must be a named curve (a contours Contour)")
    omega = check_range("omega", omega, 0.0, 1e4, low_open=True)
    passes = check_range("passes", passes, 0.0, 1e4, low_open=True)
    accel = check_range("accel", accel, 0.0, 1e7, low_open=True)
    jerk = check_range("jerk", jerk, 0.0, 1e10, low_open=True)
    V = float(contour.max_speed_per_rad())
    feed = omega * V
    end = passes * TWO_PI * V  # sigma at the end of the passes (mm)
    segments: List = []
    t, s = _transition(segments, 0.0, 0.0, 0.0, feed, accel, jerk)
    ramp = t
    speed = feed
    done = []
    for k, (t_k, r) in enumerate(_checked_changes(changes)):
        if t_k < t:
            what = "the start ramp" if k == 0 else f"change {k - 1}"
            raise ValueError(f"changes[{k}] time = {t_k!r} s is before {what} ends: it must be in [{t:.6g}, 1e6] s")
        if t_k > t:
            segments.append((t, s, speed, 0.0, 0.0))
            s += speed * (t_k - t)
            t = t_k
        t, s = _transition(segments, t, s, speed, feed * r, accel, jerk)
        speed = feed * r
        if s > end:
            raise ValueError(f"changes[{k}] time = {t_k!r} s: the change ends past the passes' end "
                             f"({end:.6g} mm of sigma), so it must start earlier")
        done.append((t_k, t, r))
    segments.append((t, s, speed, 0.0, 0.0))
    t += (end - s) / speed
    segments.append((t, end, speed, 0.0, 0.0))  # the end: the kernel holds sigma here (the run's last sample)
    peak = max([feed] + [feed * r for _, _, r in done])
    return OverrideProfile(tuple(tuple(float(x) for x in seg) for seg in segments), V, TWO_PI * V, accel, jerk, peak,
                           ramp_time=ramp, revolutions=passes, changes=tuple(done), feed_mm_s=feed)


def change_duration(v1: float, v2: float, accel: float = DEFAULT_ACCEL, jerk: float = DEFAULT_JERK) -> float:
    """Duration (s) of the jerk-limited change from v1 to v2 (mm/s) at rest acceleration at both ends."""
    return change_time(abs(v2 - v1), accel, jerk) if v2 != v1 else 0.0


def latest_start(profile: OverrideProfile, share: float) -> float:
    """The time (s) the reference reaches ``share`` of the passes' sigma at the speed in force
    after the profile's last change (or the start ramp): where a draw's next change may start by."""
    seg = profile.segments[-2]  # the last cruise
    target = share * profile.revolutions * TWO_PI * profile.speed_per_rad
    return seg[0] + max(target - seg[1], 0.0) / seg[2] if seg[2] > 0.0 else math.inf
