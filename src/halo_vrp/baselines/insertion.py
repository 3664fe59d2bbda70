"""Routes completed by cheapest insertion: a start for the polish from partial plans.

The online joint plans and ``polish-rh`` start from what each robot already plans; the tasks no
one plans go in where the longest route grows least.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.instance import Instance, route_length


def complete_routes(inst: Instance, routes: list[list[int]], keep=()) -> list[np.ndarray]:
    """``routes`` (task indices per robot) without repeated tasks, every missing task inserted
    where the longest route grows least (ties: the least added length): a start for the polish.
    Routes in ``keep`` are left as they are. Euclidean instances (robots may be away from
    their depots, as online); an idle robot's way home counts once it gets a task."""
    seen: set[int] = {t for i in keep for t in routes[i]}
    routes = [
        list(r) if i in keep else [t for t in r if not (t in seen or seen.add(t))]
        for i, r in enumerate(routes)
    ]
    starts, ends, tasks = inst.robot_starts, inst.robot_depots, inst.tasks
    lengths = np.array(
        [route_length(starts[i], ends[i], tasks[r]) for i, r in enumerate(routes)], float
    )
    lengths[[len(r) == 0 for r in routes]] = 0.0
    for t in range(inst.num_tasks):
        if t in seen:
            continue
        best = None
        for i, r in enumerate(routes):
            if i in keep:
                continue
            path = np.concatenate([starts[i][None], tasks[r], ends[i][None]])
            a, b = path[:-1], path[1:]
            add = np.hypot(*(a - tasks[t]).T) + np.hypot(*(b - tasks[t]).T) - np.hypot(*(b - a).T)
            if not r:  # an idle robot's way home is not yet in its length
                add = add + np.hypot(*(ends[i] - starts[i]))
            k = int(np.argmin(add))
            new = lengths[i] + add[k]
            peak = max(new, max((lengths[j] for j in range(len(routes)) if j != i), default=0.0))
            if best is None or (peak, add[k]) < best[0]:
                best = ((peak, add[k]), i, k)
        _, i, k = best
        routes[i].insert(k, t)
        lengths[i] += best[0][1]
        seen.add(t)
    return [np.asarray(r, np.int64) for r in routes]
