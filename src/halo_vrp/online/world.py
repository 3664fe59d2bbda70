"""The online world: tasks appearing, robots sensing, talking, replanning and moving.

One :class:`World` is one mission under one of two endings:

- ``beacon=True``: robots never decide by themselves that the mission is over; when the last
  task is done a beacon reaches every alive robot at that exact moment and each drives straight
  home. The run stops there and the homing legs are computed exactly.
- ``beacon=False`` (the local rule): robot ``i`` goes home when it knows no outstanding task and
  either it knows all ``N`` tasks done, or its coverage (its own sightings and what messages
  told it) shows every cell seen since the last moment a task may have appeared as far as it
  knows (it looked everywhere and found nothing; :meth:`World._proof_start`): tasks appear only
  at the start and at the first ``H`` completions, and messages carry when each known task was
  done. It keeps sensing and listening at home and leaves again if it learns of an outstanding
  task or of a completion. The run stops when every task is done and every alive robot is
  home; if every alive robot is home (two steps running, nothing learned) with tasks left, it
  stops flagged ``"incomplete"``. Either world stops flagged ``"max_time"`` at ``config.max_time``.

A step at time ``t``: crashed robots drop out; every alive robot senses (tasks within ``r``, and
the places of known tasks now gone), then alive robots within ``tau`` swap what they knew at the
start of the exchange (each directed message lost with probability ``p``); robots whose
knowledge changed replan; every robot spends ``dt`` of travel along its plan, then toward its
exploration cell or home. Arrivals are resolved in time order: the first arrival does the task
(and a hidden task appears), a later one is a duplicate arrival.
"""

from __future__ import annotations

import copy
import time as clock
from dataclasses import dataclass, field
from itertools import chain

import numba as nb
import numpy as np
from scipy.spatial import cKDTree

from halo_vrp.errors import HaloError
from halo_vrp.online.config import SimConfig
from halo_vrp.online.knowledge import CoverageGrid
from halo_vrp.online.policies import Policy, RobotView
from halo_vrp.online.result import record_frame

HIDDEN, ACTIVE, DONE = 0, 1, 2
_EPS = 1e-12


@dataclass(frozen=True)
class Scenario:
    """The random draws of a mission, shared by both endings.

    Attributes
    ----------
    depots
        Shape ``(M, 2)``: robot ``i`` starts and ends at ``depots[i]``.
    tasks
        Shape ``(N, 2)``: the first ``config.num_initial`` are active at ``t = 0``; the others
        appear in index order, one per completion.
    crash_times
        Shape ``(M,)``: when each robot crashes, ``inf`` for robots that never do.
    """

    depots: np.ndarray
    tasks: np.ndarray
    crash_times: np.ndarray

    @classmethod
    def sample(cls, config: SimConfig) -> Scenario:
        """Depots, then tasks, then crashing robots and times, from ``config.seed``."""
        rng = np.random.default_rng(config.seed)
        depots = rng.random((config.num_robots, 2))
        tasks = rng.random((config.num_tasks, 2))
        crash = np.full(config.num_robots, np.inf)
        who = rng.choice(config.num_robots, size=config.num_crashing, replace=False)
        if config.crash_time is None:
            crash[who] = rng.uniform(0.0, 0.5 * config.reference_horizon, size=len(who))
        else:
            crash[who] = config.crash_time
        return cls(depots, tasks, crash)


@dataclass
class Outcome:
    """What one world measured; :func:`halo_vrp.online.simulate` turns two into a result."""

    end_time: float
    completion_time: float
    status: str
    tasks_completed: int
    distance: np.ndarray
    replan_ms: list[float]
    messages: int
    messages_delivered: int
    duplicate_arrivals: int
    targets_taken_by_others: int
    waypoints: list[list[tuple[float, float, float]]] | None
    completions: list[tuple[int, int, float, float, float]] = field(default_factory=list)
    frames: list[dict] | None = None


def _extend(track: list[tuple[float, float, float]], points: list[tuple[float, float, float]]):
    """Append ``points`` (whose first point is ``track[-1]``), merging equal-velocity legs."""
    for p in points[1:]:
        if len(track) >= 2:
            (t0, x0, y0), (t1, x1, y1) = track[-2], track[-1]
            d01, d12 = t1 - t0, p[0] - t1
            if d01 > _EPS and d12 > _EPS:
                v = ((x1 - x0) / d01, (y1 - y0) / d01)
                w = ((p[1] - x1) / d12, (p[2] - y1) / d12)
                if abs(v[0] - w[0]) < 1e-9 and abs(v[1] - w[1]) < 1e-9:
                    track[-1] = p
                    continue
        if p[0] - track[-1][0] > _EPS or p[1:] != track[-1][1:]:
            track.append(p)


def _cut(points: list[tuple[float, float, float]], t: float) -> list[tuple[float, float, float]]:
    """The polyline ``points`` (time-stamped, increasing) up to time ``t``, ending exactly there."""
    out = [points[0]]
    for a, b in zip(points, points[1:], strict=False):
        if b[0] <= t:
            out.append(b)
            continue
        if b[0] - a[0] > _EPS:
            s = (t - a[0]) / (b[0] - a[0])
            out.append((t, a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2])))
        break
    if out[-1][0] < t:
        out.append((t, out[-1][1], out[-1][2]))
    return out


def _length(points: list[tuple[float, float, float]]) -> float:
    return float(
        sum(np.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(points, points[1:], strict=False))
    )


def _ids(seq) -> np.ndarray:
    """Task ids (a list or tuple of ints) as an int64 array, shape ``(len(seq),)``.

    ``fromiter`` skips the per-element type discovery of ``np.array``: views carry every
    neighbour's plan, up to ``N`` ids each, at every replan.
    """
    return np.fromiter(seq, dtype=np.int64, count=len(seq))


@nb.njit(cache=True)
def _exchange(
    row, dst, s_known, s_done, s_cov, s_crashed, s_claim_by, s_claim_t, s_done_t,
    known, known_done, coverage, crashed, claim_by, claim_t, done_t, crash_t, head, done_by, now,
):  # fmt: skip
    """Deliver the messages ``e`` to robot ``dst[e]`` (shape ``(E,)``) in order, in place.

    ``s_*[row[e]]`` is the sender's row as it was before the exchange (``s_*`` of shape ``(S,
    N)``, ``(S, C)`` or ``(S, M)``, one row per sender); ``known`` ... ``claim_t`` the fleet's
    knowledge (shape ``(M, N)``, ``(M, C)``, ``(M, M)``), updated as
    :meth:`World._communicate` describes; ``s_done_t`` / ``done_t`` the bounds on when known
    tasks were done and ``crash_t`` (shape ``(M,)``) when each robot last learned of a crash
    (:attr:`World.done_t`, :attr:`World.crash_t`); ``head`` (shape ``(M,)``) each robot's
    current target, ``-1`` for none; ``now`` the time. Returns each robot's count of news
    (shape ``(M,)``: messages that taught it tasks, completions or crashes) and the count of
    targets learned taken by others.

    Compiled because a large fleet exchanges hundreds of messages a step, each touching rows of
    ``N`` entries, and the Python loop over them was a quarter of a run. Message by message it
    does what that loop did, so the counts are the same.
    """
    n = s_known.shape[1]
    news = np.zeros(known.shape[0], dtype=np.int64)
    taken = 0
    for e in range(len(dst)):
        d, k = dst[e], row[e]
        new = False
        for j in range(n):
            if s_known[k, j] and not known[d, j]:
                known[d, j] = True
                new = True
        news[d] += new
        # the completions it learns (World._learn_done_many), and the bounds on when
        new, hit = False, False
        for j in range(n):
            if s_done[k, j]:
                if not known_done[d, j]:
                    new = True
                    hit |= j == head[d]
                    known_done[d, j] = True
                    known[d, j] = True
                done_t[d, j] = min(done_t[d, j], s_done_t[k, j])
        if new:
            taken += hit and done_by[head[d]] != d
            news[d] += 1
        for c in range(s_cov.shape[1]):
            if s_cov[k, c] > coverage[d, c]:
                coverage[d, c] = s_cov[k, c]
        new = False
        for j in range(s_crashed.shape[1]):
            if s_crashed[k, j] and not crashed[d, j]:
                crashed[d, j] = True
                new = True
                crash_t[d] = now
        news[d] += new
        # the newest claim wins
        for j in range(n):
            if s_claim_t[k, j] > claim_t[d, j]:
                claim_by[d, j] = s_claim_by[k, j]
                claim_t[d, j] = s_claim_t[k, j]
    return news, taken


class World:
    """One mission of ``config`` under ``policy``; see the module docstring for the rules.

    Parameters
    ----------
    config
        The mission.
    policy
        Plans each robot's route from its :class:`RobotView`.
    beacon
        Which ending (module docstring).
    trace
        Record waypoints and completions.
    scenario
        The random draws; sampled from ``config`` when ``None``.
    """

    def __init__(
        self,
        config: SimConfig,
        policy: Policy,
        *,
        beacon: bool,
        trace: bool = False,
        scenario: Scenario | None = None,
    ) -> None:
        self.config, self.policy, self.beacon = config, policy, beacon
        sc = scenario or Scenario.sample(config)
        m, n = config.num_robots, config.num_tasks
        self.depots, self.tasks, self.crash_times = sc.depots, sc.tasks, sc.crash_times
        self.task_tree = cKDTree(self.tasks)
        self.grid = CoverageGrid(config.obs_radius)
        # message loss has its own stream so both endings share the scenario's draws
        self.msg_rng = np.random.default_rng([config.seed, 1])
        self.status = np.full(n, HIDDEN, dtype=np.int8)
        self.status[: config.num_initial] = ACTIVE
        self.next_hidden = config.num_initial
        self.done_by = np.full(n, -1, dtype=np.int64)
        self.completed = 0
        self.last_completion = 0.0
        self.t = 0.0
        self.pos = self.depots.copy()
        self.alive = self.crash_times > 0.0
        self.known = np.zeros((m, n), dtype=bool)
        self.known_done = np.zeros((m, n), dtype=bool)
        self.planned_for = np.zeros((m, n), dtype=bool)
        # who robot i last heard had a task in its plan, and when: plans are claims, the newest
        # one known wins, and messages carry them on (RobotView.claims)
        self.claim_by = np.full((m, n), -1, dtype=np.int64)
        self.claim_t = np.full((m, n), -np.inf)
        self.memory: list[dict] = [{} for _ in range(m)]  # each robot's (RobotView.memory)
        self.coverage = np.full((m, len(self.grid)), -np.inf)
        self.sweep_start = np.zeros(m)
        # what the local rule's proof reads (_proof_start): done_t[i, j] bounds when task j was
        # done as far as robot i knows (its doer's time, carried by messages, else when a robot
        # saw it gone), crash_t[i] is when i last learned of a crash
        self.done_t = np.full((m, n), np.inf)
        self.crash_t = np.zeros(m)
        self.done_time = np.full(n, np.inf)  # when each task was done (the world's truth)
        self.going_home = np.zeros(m, dtype=bool)
        self.at_home = np.zeros(m, dtype=bool)
        self.home_time = np.zeros(m)
        self.plans: list[list[int]] = [[] for _ in range(m)]
        self.heard_sig: list[tuple] = [() for _ in range(m)]
        self.distance = np.zeros(m)
        self.replan_ms: list[float] = []
        self.messages = self.delivered = self.duplicates = self.taken = 0
        self.news = 0
        # set when the endings first part: a robot goes home by the local rule, or waits at the
        # rally point where the beacon world's robot would wait at its depot (StandingOrders);
        # until then both worlds agree
        self.endings_parted = False
        self.trace = trace
        self.waypoints = [[(0.0, float(x), float(y))] for x, y in self.pos] if trace else None
        self.completions: list[tuple[int, int, float, float, float]] = []
        self.frames: list[dict] | None = [] if trace else None
        self._sent_plans: dict[tuple[int, int], tuple] = {}  # (sender, receiver) -> plan
        self._alive = np.flatnonzero(self.alive)
        self.heard: list[list[int]] = [[] for _ in range(m)]
        self._news_before, self._idle_steps = 0, 0
        # robots i believes crashed: seen standing still, away from their depot, two steps running
        self.known_crashed = np.zeros((m, m), dtype=bool)
        self._last_seen = np.full((m, m), -np.inf)  # when i last saw j
        self._seen_pos = np.zeros((m, m, 2))  # where
        orders = getattr(policy, "standing_orders", None)
        self.orders = None if orders is None else orders(self.depots, self.grid.centres, n)
        self._wakes = [] if self.orders is None else sorted(self.orders.wake_times.tolist())

    def fork(self) -> World:
        """An independent copy of this world, to run on from here as :meth:`run` would.

        Arrays, lists (one level down: plans, tracks) and dicts are copied, the message-loss
        stream too; the scenario, the policy and the other read-only parts are shared.
        """
        other = copy.copy(self)
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                value = value.copy()
            elif isinstance(value, list):
                # plans, heard and tracks hold lists, memory dicts; the rest numbers or tuples
                nested = bool(value) and isinstance(value[0], list | dict)
                value = [v.copy() for v in value] if nested else value.copy()
            elif isinstance(value, dict):
                value = dict(value)
            elif isinstance(value, np.random.Generator):
                bits = type(value.bit_generator)()
                bits.state = value.bit_generator.state
                value = np.random.Generator(bits)
            setattr(other, name, value)
        return other

    # ---------------------------------------------------------------- learning
    def _news(self, i: int, t: float) -> None:
        self.sweep_start[i] = t
        self.news += 1

    def _sense(self, alive: np.ndarray) -> None:
        """Alive robots (shape ``(a,)``) see the tasks within ``r``: new active ones, and known
        ones now done (:meth:`_learn_done_many`); then their coverage cells.

        All (robot, task) sightings are handled at once, as flat arrays: each robot changes
        only its own rows, so this is what a loop over the robots did, news counts included.
        """
        t = self.t
        near = self.task_tree.query_ball_point(self.pos[alive], self.config.obs_radius)
        counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
        ids = np.fromiter(chain.from_iterable(near), dtype=np.int64, count=int(counts.sum()))
        who = np.repeat(alive, counts)  # sightings: robot who[s] sees task ids[s]
        st = self.status[ids]
        new = (st == ACTIVE) & ~self.known[who, ids]
        self.known[who[new], ids[new]] = True
        self._news_many(np.unique(who[new]), t)
        # completions seen of tasks it knew of and did not know done
        done = (st == DONE) & self.known[who, ids] & ~self.known_done[who, ids]
        self._learn_done_many(who[done], ids[done], t)
        if self.orders is not None:
            self._sense_robots(alive)
        seen = self.grid.in_view(self.pos[alive])
        cov = self.coverage[alive]
        cov[seen] = t
        self.coverage[alive] = cov

    def _learn_done_many(self, who: np.ndarray, ids: np.ndarray, t: float) -> None:
        """Robot ``who[s]`` learns that task ``ids[s]`` is done (shape ``(s,)`` each; pairs
        distinct, not known done before).

        Each robot learning something has news; one whose current target is among what it
        learns, done by another robot, counts a target taken by others.
        """
        if len(who) == 0:
            return
        head = np.array([p[0] if p else -1 for p in self.plans], dtype=np.int64)
        hit = ids == head[who]
        self.taken += int((self.done_by[ids[hit]] != who[hit]).sum())
        self.known_done[who, ids] = True
        self.known[who, ids] = True
        self.done_t[who, ids] = t  # seen gone now (pairs not known done: no bound yet)
        self._news_many(np.unique(who), t)

    def _news_many(self, robots: np.ndarray, t: float) -> None:
        """:meth:`_news` for each of ``robots`` (shape ``(a,)``, distinct)."""
        self.sweep_start[robots] = t
        self.news += len(robots)

    def _sense_robots(self, alive: np.ndarray) -> None:
        """Alive robots see every robot within ``r``, crashed ones included, and spot crashes.

        A robot seen at the same place on two steps running, not at its depot (nor, without
        the beacon, at the rally point), has stopped where no policy with standing orders
        stops (they wait only there): it is taken for crashed. A wrong guess costs only help it
        did not need. All (robot, robot) sightings are handled at once, as in :meth:`_sense`.
        """
        t, dt = self.t, self.config.dt
        near = cKDTree(self.pos).query_ball_point(self.pos[alive], self.config.obs_radius)
        counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
        js = np.fromiter(chain.from_iterable(near), dtype=np.int64, count=int(counts.sum()))
        who = np.repeat(alive, counts)
        who, js = who[js != who], js[js != who]
        p = self.pos[js]
        still = (self._last_seen[who, js] >= t - dt - _EPS) & (
            np.abs(self._seen_pos[who, js] - p).max(axis=1) < _EPS
        )
        away = np.abs(p - self.depots[js]).max(axis=1) > _EPS
        if not self.beacon and self.orders.rally is not None:  # robots wait there too
            away &= np.abs(p - self.orders.rally).max(axis=1) > _EPS
        new = still & away & ~self.known_crashed[who, js]
        self.known_crashed[who[new], js[new]] = True
        self.crash_t[who[new]] = t
        self._news_many(np.unique(who[new]), t)
        self._last_seen[who, js] = t
        self._seen_pos[who, js] = p

    def _communicate(self, alive: np.ndarray) -> list[list[int]]:
        heard: list[list[int]] = [[] for _ in range(self.config.num_robots)]
        src, dst = self._messages(alive)
        if len(src):
            self._deliver(src, dst, heard)
        return heard

    def _messages(self, alive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Senders and receivers (shape ``(E,)`` each) of this step's delivered messages.

        Every ordered pair of alive robots within ``tau`` is a message; each is lost with
        probability ``p`` (the world's own stream). Counts sent and delivered messages.
        """
        none = np.zeros(0, dtype=np.int64)
        if len(alive) < 2 or self.config.comm_radius <= 0:
            return none, none
        pairs = cKDTree(self.pos[alive]).query_pairs(self.config.comm_radius, output_type="ndarray")
        if len(pairs) == 0:
            return none, none
        src = alive[np.concatenate([pairs[:, 0], pairs[:, 1]])]
        dst = alive[np.concatenate([pairs[:, 1], pairs[:, 0]])]
        self.messages += len(src)
        keep = self.msg_rng.random(len(src)) >= self.config.message_loss
        self.delivered += int(keep.sum())
        return src[keep], dst[keep]

    def _deliver(self, src: np.ndarray, dst: np.ndarray, heard: list[list[int]]) -> None:
        """Message ``e`` takes what robot ``src[e]`` knew before the exchange to ``dst[e]``."""
        head = np.array([p[0] if p else -1 for p in self.plans], dtype=np.int64)
        # everyone sends what it knew before the exchange: the result is order-free. One copy
        # of each sender's rows, however many robots it reaches
        senders, row = np.unique(src, return_inverse=True)
        news, taken = _exchange(
            row,
            dst,
            self.known[senders],
            self.known_done[senders],
            self.coverage[senders],
            self.known_crashed[senders],
            self.claim_by[senders],
            self.claim_t[senders],
            self.done_t[senders],
            self.known,
            self.known_done,
            self.coverage,
            self.known_crashed,
            self.claim_by,
            self.claim_t,
            self.done_t,
            self.crash_t,
            head,
            self.done_by,
            self.t,
        )
        self.taken += int(taken)
        self.news += int(news.sum())
        self.sweep_start[news > 0] = self.t
        plans = {s: tuple(self.plans[s]) for s in senders.tolist()}
        for s, d in zip(src.tolist(), dst.tolist(), strict=True):
            heard[d].append(s)
            self._sent_plans[(s, d)] = plans[s]

    # ---------------------------------------------------------------- planning
    def _view(self, i: int, outstanding: np.ndarray, heard: list[int]) -> RobotView:
        ids = np.flatnonzero(outstanding)
        central = getattr(self.policy, "central", False)
        if central:
            heard = [int(j) for j in self._alive if j != i]
        nb = np.array(sorted(heard), dtype=np.int64)
        npos = self.pos[nb]
        links = (
            np.hypot(*(npos[:, None] - npos[None]).transpose(2, 0, 1)) <= self.config.comm_radius
        )
        np.fill_diagonal(links, False)
        silent_pos = silent_dep = np.zeros((0, 2))
        if self.policy.uses_silent:
            seen = cKDTree(self.pos[self._alive]).query_ball_point(
                self.pos[i], self.config.obs_radius
            )
            quiet = sorted(set(self._alive[seen].tolist()) - set(nb.tolist()) - {i})
            silent_pos, silent_dep = self.pos[quiet], self.depots[quiet]
        return RobotView(
            time=self.t,
            robot=i,
            position=self.pos[i].copy(),
            depot=self.depots[i],
            task_ids=ids,
            task_positions=self.tasks[ids],
            neighbour_ids=nb,
            neighbour_positions=npos,
            neighbour_depots=self.depots[nb],
            neighbour_plans=tuple(
                _ids(self.plans[s] if central else self._sent_plans[(int(s), i)]) for s in nb
            ),
            neighbour_links=links,
            silent_positions=silent_pos,
            silent_depots=silent_dep,
            obs_radius=self.config.obs_radius,
            comm_radius=self.config.comm_radius,
            roster=self.depots,
            num_tasks=self.config.num_tasks,
            crashed=np.flatnonzero(self.known_crashed[i]),
            claims=self.claim_by[i, ids],
            memory=self.memory[i],
        )

    def _decide(self, alive: np.ndarray, heard: list[list[int]]) -> None:
        if getattr(self.policy, "central", False):
            # a central planner (e.g. OR-Tools receding horizon) knows every active and done
            # task, and each robot's view holds every other alive robot as a neighbour
            self.known[alive] |= self.status != HIDDEN
            self.known_done[alive] |= self.status == DONE
            self.done_t[alive] = self.done_time
        outstanding = self.known & ~self.known_done
        changed = (outstanding != self.planned_for).any(axis=1)
        if self._wakes and self._wakes[0] <= self.t:
            while self._wakes and self._wakes[0] <= self.t:
                self._wakes.pop(0)
            changed[:] = True
        n = self.config.num_tasks
        for i in alive:
            if not outstanding[i].any():
                self.plans[i] = []
                self.planned_for[i] = False
                swept = bool((self.coverage[i] >= self.sweep_start[i]).all())
                if not self.beacon and (
                    self.known_done[i].sum() == n
                    or (self.coverage[i] >= self._proof_start(i)).all()
                ):
                    self.going_home[i] = True
                    self.endings_parted = True
                else:
                    self._leave_home(i)
                    if swept:
                        self.sweep_start[i] = self.t
                continue
            self._leave_home(i)
            sig = ()
            if self.policy.uses_neighbours:
                sig = tuple((s, self._sent_plans[(s, int(i))]) for s in sorted(heard[i]))
            if not changed[i] and sig == self.heard_sig[i]:
                continue
            view = self._view(int(i), outstanding[i], heard[i])
            start = clock.perf_counter()
            plan = np.asarray(self.policy.plan(view), dtype=np.int64)
            self.replan_ms.append(1e3 * (clock.perf_counter() - start))
            if len(np.unique(plan)) != len(plan) or not outstanding[i, plan].all():
                raise HaloError(f"policy {self.policy.name!r} planned tasks robot {i} cannot do")
            self.plans[i] = plan.tolist()
            self.planned_for[i] = outstanding[i]
            self.claim_by[i, plan] = i
            self.claim_t[i, plan] = self.t
            self.heard_sig[i] = sig

    def _proof_start(self, i: int) -> float:
        """Since when robot ``i``'s coverage must show no task for it to know none is left.

        A task appears only at the start or at one of the first ``H`` completions (``H`` the
        mission's hidden count, known to robots as ``N`` is): it was visible in any cell seen
        after it appeared, until done. So the proof runs from the last time a task may have
        appeared as far as ``i`` knows: with ``H`` known completions whose bounds are at most
        ``b``, the ``H``-th completion happened by ``b``; with fewer, the latest known
        completion (later ones are unknown to it, and the rule is a best effort there). A crash
        it learned of restarts the proof (a crashed robot's tasks may be anywhere).
        """
        hidden = self.config.num_tasks - self.config.num_initial
        start = float(self.crash_t[i])
        if hidden == 0:
            return start
        bounds = self.done_t[i, self.known_done[i]]
        if len(bounds) == 0:
            return start
        if len(bounds) >= hidden:
            return max(start, float(np.partition(bounds, hidden - 1)[hidden - 1]))
        return max(start, float(bounds.max()))

    def _leave_home(self, i: int) -> None:
        self.going_home[i] = False
        self.at_home[i] = False

    # ---------------------------------------------------------------- motion
    def _move(self, i: int, arrivals: list[tuple[float, int, int]]) -> list[tuple]:
        t = self.t
        budget = min(self.config.dt, max(0.0, self.crash_times[i] - t))
        x, y = self.pos[i]
        points = [(t, float(x), float(y))]
        plan, k, explore = self.plans[i], 0, None
        while budget > _EPS:
            if k < len(plan):
                target = self.tasks[plan[k]]
            elif self.going_home[i]:
                target = self.depots[i]
            else:
                if explore is None:
                    todo = self._todo(i, t)
                    here = np.array([x, y])
                    # nothing of its own left to explore before it may roam: wait at the depot
                    # (or, without the beacon, at the rally point)
                    explore = self._wait_at(i) if todo is None else self.grid.nearest(here, todo)
                    if explore is None:
                        break
                target = explore
            dx, dy = target[0] - x, target[1] - y
            d = float(np.hypot(dx, dy))
            if d <= budget:
                x, y, t, budget = float(target[0]), float(target[1]), t + d, budget - d
                if d > 0:
                    points.append((t, x, y))
                if k < len(plan):
                    arrivals.append((t, i, plan[k]))
                    k += 1
                    continue
                if self.going_home[i] and not self.at_home[i]:
                    self.at_home[i] = True
                    self.home_time[i] = t
                break
            x, y, t = x + dx / d * budget, y + dy / d * budget, t + budget
            points.append((t, x, y))
            budget = 0.0
        self.plans[i] = plan[k:]
        self.pos[i] = (x, y)
        return points

    def _wait_at(self, i: int) -> np.ndarray:
        """Where robot ``i`` waits with nothing of its own to explore before it may roam."""
        rally = None if self.orders is None else self.orders.rally
        if self.beacon or rally is None:
            return self.depots[i]
        self.endings_parted = True  # the beacon world's robot waits at its depot
        return rally

    def _todo(self, i: int, t: float) -> np.ndarray | None:
        """Cells robot ``i`` explores toward, shape ``(C,)`` bool; ``None``: wait (``_wait_at``).

        Those not seen since its sweep began, else those not in view now (it keeps patrolling).
        With standing orders, its own cells first; before it may roam only its own unseen ones,
        and none left means waiting. Without the beacon, under standing orders with a rally
        point, "unseen" means not seen since the local rule's proof start (:meth:`_proof_start`):
        the robot explores what it needs to know the mission over, and the endings part where
        that differs from what the beacon world's robot explores.
        """
        if self.beacon or self.orders is None or self.orders.rally is None:
            return self._explore(i, t, self.coverage[i] < self.sweep_start[i])
        local = self._explore(i, t, self.coverage[i] < self._proof_start(i))
        if not self.endings_parted:  # what the beacon world's robot explores, until they part
            todo = self._explore(i, t, self.coverage[i] < self.sweep_start[i])
            if (todo is None) != (local is None) or (todo is not None and (todo != local).any()):
                self.endings_parted = True
        return local

    def _explore(self, i: int, t: float, fresh: np.ndarray) -> np.ndarray | None:
        """:meth:`_todo` with ``fresh`` (shape ``(C,)``) the cells not yet seen."""
        if self.orders is not None:
            # a crashed robot's cells are everyone's to explore
            own = self.orders.cells[i] | self.orders.cells[self.known_crashed[i]].any(axis=0)
            if t < self.orders.roam_after[i]:
                return fresh & own if (fresh & own).any() else None
            for todo in (fresh, self.coverage[i] < t):
                if (todo & own).any():
                    return todo & own
                if todo.any():
                    return todo
        return fresh if fresh.any() else self.coverage[i] < t

    def _resolve(self, arrivals: list[tuple[float, int, int]]) -> None:
        for t, i, j in sorted(arrivals):
            if self.status[j] == ACTIVE:
                self.status[j] = DONE
                self.done_by[j] = i
                self.done_time[j] = t
                self.completed += 1
                self.last_completion = t
                self.completions.append((j, i, t, float(self.tasks[j, 0]), float(self.tasks[j, 1])))
                if self.next_hidden < self.config.num_tasks:
                    self.status[self.next_hidden] = ACTIVE
                    self.next_hidden += 1
            else:
                self.duplicates += 1
                self.taken += 1
            self.known_done[i, j] = True
            self.done_t[i, j] = min(self.done_t[i, j], t)
            self.planned_for[i, j] = False
            self._news(i, t)

    # ---------------------------------------------------------------- run
    def run(self) -> Outcome:
        """Simulate to the end of the mission (module docstring) and report it."""
        while True:
            self.begin_step()
            outcome = self.end_step()
            if outcome is not None:
                return outcome

    def begin_step(self) -> None:
        """First half of a step: crashed robots drop out, then sense, communicate and replan.

        Afterwards ``plans`` holds each alive robot's route for this step's motion and ``heard``
        (length ``M``) the robots whose message reached each robot; a caller may rewrite
        ``plans`` (to known outstanding tasks) before :meth:`end_step`. ``run`` is exactly
        ``begin_step`` then ``end_step`` until the latter returns an outcome.
        """
        self.alive &= self.crash_times > self.t
        alive = np.flatnonzero(self.alive)
        self._alive = alive
        self._news_before = self.news
        self._sense(alive)
        self.heard = self._communicate(alive)
        self._decide(alive, self.heard)

    def end_step(self) -> Outcome | None:
        """Second half of a step: move, resolve arrivals, advance the clock, test the ending.

        Returns
        -------
        Outcome or None
            The mission's outcome if it ended in this step (module docstring), else ``None``.
        """
        cfg = self.config
        # after sensing, messages and replanning, before moving uses the plans up
        record_frame(self.frames, self.t, self.known, self.plans)
        arrivals: list[tuple[float, int, int]] = []
        steps = {int(i): self._move(int(i), arrivals) for i in self._alive}
        self._resolve(arrivals)
        if self.beacon and self.completed == cfg.num_tasks:
            return self._beacon_end(steps)
        for i, pts in steps.items():
            self.distance[i] += _length(pts)
            if self.trace:
                _extend(self.waypoints[i], pts)
        self.t += cfg.dt
        if not self.beacon:
            survivors = np.flatnonzero(self.alive & (self.crash_times > self.t))
            if not self.at_home[survivors].all():
                self._idle_steps = 0
            elif self.completed == cfg.num_tasks:
                end = max(self.last_completion, float(self.home_time[survivors].max()))
                return self._outcome(end, "ok")
            else:
                # every survivor home with tasks left: give up after two steps learning nothing
                idle = self.news == self._news_before
                self._idle_steps = self._idle_steps + 1 if idle else 0
                if self._idle_steps >= 2:
                    return self._outcome(float("nan"), "incomplete")
        # run() used to test the safety stop before each step; testing it after each is the same
        # test, as max_time > dt means it could never fire before the first step
        if self.t >= cfg.max_time - _EPS:
            return self._outcome(float("nan"), "max_time")
        return None

    def _beacon_end(self, steps: dict[int, list[tuple]]) -> Outcome:
        """Stop at the last completion ``t_c``; every robot alive then drives straight home."""
        tc = self.last_completion
        end = tc
        for i, pts in steps.items():
            pts = _cut(pts, tc)
            if self.crash_times[i] > tc:
                p, home = np.array(pts[-1][1:]), self.depots[i]
                leg = float(np.hypot(*(home - p)))
                stop = min(tc + leg, self.crash_times[i])
                if stop - tc > _EPS:
                    s = (stop - tc) / leg
                    q = p + s * (home - p)
                    pts = [*pts, (stop, float(q[0]), float(q[1]))]
                if self.crash_times[i] > tc + leg:
                    end = max(end, tc + leg)
            self.distance[i] += _length(pts)
            if self.trace:
                _extend(self.waypoints[i], pts)
        return self._outcome(end, "ok")

    def _outcome(self, end: float, status: str) -> Outcome:
        return Outcome(
            end_time=end,
            completion_time=self.last_completion
            if self.completed == self.config.num_tasks
            else float("nan"),
            status=status,
            tasks_completed=self.completed,
            distance=self.distance.copy(),
            replan_ms=self.replan_ms,
            messages=self.messages,
            messages_delivered=self.delivered,
            duplicate_arrivals=self.duplicates,
            targets_taken_by_others=self.taken,
            waypoints=self.waypoints,
            completions=self.completions,
            frames=self.frames,
        )
