import numpy as np
import pytest

from halo_vrp.online import OwnRoute, SimConfig
from halo_vrp.online.robot import knowledge
from halo_vrp.online.robot.knowledge import CoverageGrid, Knowledge

SMALL = dict(num_robots=4, num_tasks=30)


def test_coverage_cells_wholly_in_view():
    grid = CoverageGrid(0.3)
    assert grid.cell <= 0.15
    seen = grid.in_view(np.array([[0.5, 0.5]]))[0]
    corners = np.abs(grid.centres - 0.5) + grid.cell / 2
    assert (np.hypot(*corners[seen].T) <= 0.3 + 1e-12).all() and seen.any()


def _random_knowledge(rng, m=7, n=25, cells=9):
    """A fleet's knowledge in a random but consistent state (done tasks known, bounds on
    them finite), with ties in claim times."""
    kn = Knowledge(m, n, cells)
    kn.known[:] = rng.random((m, n)) < 0.4
    kn.known_done[:] = kn.known & (rng.random((m, n)) < 0.5)
    kn.done_t[kn.known_done] = rng.choice([0.3, 0.5, 0.9], size=int(kn.known_done.sum()))
    kn.coverage[:] = np.where(rng.random((m, cells)) < 0.5, rng.random((m, cells)), -np.inf)
    kn.known_crashed[:] = rng.random((m, m)) < 0.1
    claimed = rng.random((m, n)) < 0.5
    kn.claim_by[claimed] = rng.integers(0, m, size=int(claimed.sum()))
    kn.claim_t[claimed] = rng.choice([0.1, 0.2], size=int(claimed.sum()))
    return kn


@pytest.mark.parametrize("seed", range(5))
def test_a_batch_of_messages_merges_as_they_would_one_by_one_in_any_order(seed):
    rng = np.random.default_rng(seed)
    m, comm_radius = 7, 0.2
    kn = _random_knowledge(rng, m)
    # robots 0-3 wait together and hear each other (a group the batch pools), the others apart
    pos = np.vstack([np.full((4, 2), 0.5), rng.random((m - 4, 2))])
    pairs = [(s, d) for s in range(m) for d in range(m) if s != d]
    pairs = [p for p in pairs if (p[0] < 4 and p[1] < 4) or rng.random() < 0.4]
    src, dst = (np.array(x, dtype=np.int64) for x in zip(*pairs, strict=True))
    batch, single = kn.fork(), kn.fork()
    batch.merge(src, dst, 1.0, pos, comm_radius)
    messages = {s: kn.message(s) for s in range(m)}
    for e in rng.permutation(len(src)):
        single.merge_message(messages[src[e]], dst[e], 1.0)
    for name in (*knowledge.CARRIED, "crash_t", "sweep_start"):
        assert np.array_equal(getattr(batch, name), getattr(single, name)), name


def test_local_proof_runs_from_the_last_time_a_task_may_have_appeared():
    from halo_vrp.online.world import World

    def proof_start(hidden, done_t, crash_t=0.0):
        robots = World(SimConfig(2, 10, hidden=hidden, seed=0), OwnRoute(), beacon=False).robots
        kn = robots.knowledge
        known = np.isfinite(done_t)
        kn.known[0], kn.known_done[0], kn.done_t[0] = known, known, done_t
        kn.crash_t[0] = crash_t
        return robots.proof_start(0)

    bounds = np.array([0.4, 0.1, 0.9, 0.3] + [np.inf] * 6)
    # nothing hidden: no task can appear after the start, whatever completions it learns of
    assert proof_start(0.0, bounds) == 0.0
    # three hidden tasks, four known completions: the third-earliest one spawned the last
    assert proof_start(0.3, bounds) == 0.4
    # five hidden tasks, four known: another may still appear; from the latest known one
    assert proof_start(0.5, bounds) == 0.9
    assert proof_start(0.5, np.full(10, np.inf)) == 0.0
    # a crash it learned of restarts the proof
    assert proof_start(0.0, bounds, crash_t=1.5) == 1.5


def test_messages_carry_when_tasks_were_done():
    from halo_vrp.online.world import World

    world = World(SimConfig(3, 10, comm_radius=0.2, seed=0), OwnRoute(), beacon=False)
    world.pos[:] = [0.5, 0.5]
    kn = world.robots.knowledge
    kn.known[0, 4] = kn.known_done[0, 4] = True
    kn.done_t[0, 4] = 0.7  # robot 0 did it then
    kn.known[1, 4] = kn.known_done[1, 4] = True
    kn.done_t[1, 4] = 1.5  # robot 1 saw it gone then
    world.robots.move_to(np.arange(3), world.pos)
    world.robots.exchange(2.0, *world.radio.deliveries(world.pos, np.arange(3)))
    # robot 2 learns the tighter bound, robot 1 tightens its own, robot 0 keeps its own
    assert kn.done_t[:, 4].tolist() == [0.7, 0.7, 0.7]
    assert kn.known_done[2, 4]
