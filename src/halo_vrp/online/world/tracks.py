"""Robot tracks: time-stamped polylines ``[(t, x, y), ...]``, and the tolerance on them.

Motion inside a step is continuous (``halo_vrp.online.world.World``), so a robot's track over a
step is a polyline through its arrivals.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.online.config import EPS


def extend_track(track: list[tuple[float, float, float]], points: list[tuple[float, float, float]]):
    """Append ``points`` (whose first point is ``track[-1]``), merging equal-velocity legs."""
    for p in points[1:]:
        if len(track) >= 2:
            (t0, x0, y0), (t1, x1, y1) = track[-2], track[-1]
            d01, d12 = t1 - t0, p[0] - t1
            if d01 > EPS and d12 > EPS:
                v = ((x1 - x0) / d01, (y1 - y0) / d01)
                w = ((p[1] - x1) / d12, (p[2] - y1) / d12)
                if abs(v[0] - w[0]) < 1e-9 and abs(v[1] - w[1]) < 1e-9:
                    track[-1] = p
                    continue
        if p[0] - track[-1][0] > EPS or p[1:] != track[-1][1:]:
            track.append(p)


def cut_track(
    points: list[tuple[float, float, float]], t: float
) -> list[tuple[float, float, float]]:
    """The polyline ``points`` (time-stamped, increasing) up to time ``t``, ending exactly there."""
    out = [points[0]]
    for a, b in zip(points, points[1:], strict=False):
        if b[0] <= t:
            out.append(b)
            continue
        if b[0] - a[0] > EPS:
            s = (t - a[0]) / (b[0] - a[0])
            out.append((t, a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2])))
        break
    if out[-1][0] < t:
        out.append((t, out[-1][1], out[-1][2]))
    return out


def track_length(points: list[tuple[float, float, float]]) -> float:
    """Length of the polyline ``points`` (time-stamped ``(t, x, y)``)."""
    return float(
        sum(np.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(points, points[1:], strict=False))
    )
