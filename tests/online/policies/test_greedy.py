import numpy as np

from halo_vrp.online.policies.greedy import nearest_chain

SMALL = dict(num_robots=4, num_tasks=30)


def _nearest_chain_reference(start, points):
    """The plain loop :func:`nearest_chain` compiles: one ``argmin`` per step."""
    left = np.ones(len(points), dtype=bool)
    order, here = [], start
    for _ in range(len(points)):
        j = int(np.argmin(np.where(left, np.hypot(*(points - here).T), np.inf)))
        order.append(j)
        left[j] = False
        here = points[j]
    return order


def test_nearest_chain_matches_reference():
    rng = np.random.default_rng(0)
    for k in (1, 2, 7, 60, 400):
        start, points = rng.random(2), rng.random((k, 2))
        assert nearest_chain(start, points).tolist() == _nearest_chain_reference(start, points)
    # ties (repeated points, a lattice seen from its centre) go to the lower index
    ticks = np.arange(5) / 4.0
    lattice = np.stack(np.meshgrid(ticks, ticks), axis=-1).reshape(-1, 2)
    for points in (np.repeat(lattice, 2, axis=0), lattice[::-1].copy()):
        start = np.array([0.5, 0.5])
        assert nearest_chain(start, points).tolist() == _nearest_chain_reference(start, points)
