"""The robot side as the world process sees it: robots in other processes, over Zenoh.

``RemoteRobots`` takes the calls a ``World`` makes of its robot side (``sense``, ``exchange``,
``decide``, ``reached``, the plans and intents) and turns each step into messages: every alive
robot gets its observations, answers with the message it sends its neighbours, gets those of
its neighbours that the radio delivered, and answers with its plan and intent.

Lock-step (``hz=None``): the world waits for every alive robot, up to ``deadline`` seconds a
phase. Real time (``hz``): a step starts every ``1 / hz`` seconds; the messages that arrive in
its first 40 % are delivered, the answers that arrive by 90 % are taken, and a robot whose
answer is late keeps its last plan. Either way a robot that has said nothing for ``deadline``
seconds (its process killed, its computer down) is silent, and the world takes it for crashed
where it stands; a silent robot whose process says hello again rejoins at the next step, with
what its new process knows (nothing, until it hears its neighbours).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.online.config import SimConfig
from halo_vrp.online.runtime.schema import MessageError, decode, encode, key
from halo_vrp.online.runtime.transport import Inbox, publisher

log = logging.getLogger("halo.world")


def _grouped(who: np.ndarray, robots: np.ndarray) -> dict[int, np.ndarray]:
    """Positions in ``who`` of each robot's entries, in their order."""
    order = np.argsort(who, kind="stable")
    bounds = (
        np.searchsorted(who[order], robots, side="left"),
        np.searchsorted(who[order], robots, side="right"),
    )
    return {int(i): order[a:b] for i, a, b in zip(robots, *bounds, strict=True)}


class Link:
    """The world process's publishers and subscribers for one mission of ``m`` robots."""

    def __init__(self, session, mission: str, m: int) -> None:
        self.session, self.mission = session, mission
        self.obs = [publisher(session, key(mission, i, "obs")) for i in range(m)]
        self.inbox = [publisher(session, key(mission, i, "inbox")) for i in range(m)]
        self.messages = Inbox(session, key(mission, "*", "message"))
        self.answers = Inbox(session, key(mission, "*", "answer"))
        self.hellos = Inbox(session, key(mission, "*", "hello"))


class RemoteRobots:
    """The robot side of world ``world`` (0: with the beacon, 1: without) of a mission whose
    robots run in other processes (module docstring)."""

    watches_robots = True  # robots that do not watch others ignore the sightings
    endings_parted = False  # the process runs both worlds whole: nothing to fork

    def __init__(
        self,
        link: Link,
        world: int,
        config: SimConfig,
        *,
        trace: bool,
        deadline: float,
        hz: float | None = None,
    ) -> None:
        m, n = config.num_robots, config.num_tasks
        self.link, self.world, self.trace, self.deadline = link, world, trace, deadline
        self.period = None if hz is None else 1.0 / hz
        self.latency_ms: list[float] = []  # inbox sent -> answer in, per answer taken
        self._heard_from = np.full(m, time.monotonic())  # when each robot last said something
        self._tick = time.monotonic()
        self._inbox_at = 0.0
        self.plans: list[list[int]] = [[] for _ in range(m)]
        self.going_home = np.zeros(m, dtype=bool)
        self.targets_lost: list[tuple[int, int]] = []
        self.news = 0
        self.replan_ms: list[float] = []
        self.known = np.zeros((m, n), dtype=bool)
        self._explore: dict[int, np.ndarray | None] = {}
        self._wait: dict[int, np.ndarray] = {}
        self._reached: dict[int, tuple[list[int], list[float]]] = {}
        self._sent: dict[int, bytes] = {}
        self.silent: set[int] = set()  # robots that stopped answering
        self.step = -1

    def sense(self, t, robots, positions, tasks, others) -> None:
        """Send each alive robot what it observes; collect the messages they send."""
        self.step += 1
        if self.period is not None:  # a fixed rate: wait for this step's start
            self._tick = max(self._tick + self.period, time.monotonic())
            time.sleep(max(0.0, self._tick - time.monotonic()))
        who, ids, state, xy = tasks
        seen = _grouped(who, robots)
        if others is None:
            others = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)))
        rwho, rids, rxy = others
        near = _grouped(rwho, robots)
        for a, i in enumerate(robots.tolist()):
            done, when = self._reached.pop(i, ([], []))
            s, r = seen[i], near[i]
            payload = encode(
                "obs", world=self.world, step=self.step, t=t, robot=i, position=positions[a],
                reached=done, reached_t=when, task_ids=ids[s], task_states=state[s],
                task_xy=xy[s].reshape(-1, 2), robot_ids=rids[r], robot_xy=rxy[r].reshape(-1, 2),
                trace=self.trace,
            )  # fmt: skip
            self.link.obs[i].put(payload)
        self._awake = robots
        self._sent = {i: p for i, (_, p) in self._collect("message", robots, 0.4).items()}

    def rejoined(self) -> list[int]:
        """Silent robots whose process said hello again since the last call."""
        back = []
        while (sample := self.link.hellos.get(0.0)) is not None:
            try:
                i = int(decode(sample[1], "hello")["robot"])
            except MessageError as err:
                log.warning("dropped a message on %s: %s", sample[0], err)
                continue
            if i in self.silent:
                self.silent.discard(i)
                self._heard_from[i] = time.monotonic()
                back.append(i)
                log.warning("robot %d rejoined", i)
        return back

    def exchange(self, t, src, dst) -> None:
        """Forward each delivered message to its receiver; every alive robot gets an inbox
        (in real time also one whose own message came late)."""
        self._inbox_at = time.monotonic()
        for d in self._awake if self.period is not None else self._sent:
            d = int(d)
            parts = [self._sent[s] for s in src[dst == d].tolist() if s in self._sent]
            lengths = np.array([len(p) for p in parts], dtype=np.int64)
            blob = np.frombuffer(b"".join(parts), dtype=np.uint8)
            payload = encode(
                "inbox", world=self.world, step=self.step, t=t, robot=d, lengths=lengths, blob=blob
            )
            self.link.inbox[d].put(payload)

    def decide(self, alive, t) -> None:
        """Take every alive robot's answer: its plan, whether it heads home, what it explores."""
        answers = self._collect("answer", alive, 0.9)
        now = time.monotonic()
        for i, (data, _) in answers.items():
            self.latency_ms.append(1e3 * (now - self._inbox_at))
            self.plans[i] = data["plan"].tolist()
            self.going_home[i] = bool(data["home"])
            self._explore[i] = data["explore"] if bool(data["roams"]) else None
            self._wait[i] = data["wait"]
            self.targets_lost.extend((i, int(j)) for j in data["lost"])
            self.news += int(data["news"])
            self.replan_ms.extend(data["replan_ms"].tolist())
            if self.trace:
                self.known[i] = data["known"]

    def tell_everything(self, *_) -> None:
        raise HaloError("a central policy plans for the whole fleet: it does not run on robots")

    def reached(self, i: int, tasks: list[int], times: list[float]) -> None:
        """Robot ``i`` reached ``tasks``: it hears so with its next observations."""
        self._reached[i] = (list(tasks), list(times))
        self.plans[i] = self.plans[i][len(tasks) :]
        self.news += len(tasks)  # every arrival teaches its robot a completion

    def explore(self, i: int, t: float) -> np.ndarray | None:
        return self._explore.get(i)

    def wait_point(self, i: int) -> np.ndarray | None:
        """Where robot ``i`` said it waits; ``None`` (it stays) before its first answer."""
        return self._wait.get(i)

    def _collect(
        self, kind: str, robots: np.ndarray, share: float
    ) -> dict[int, tuple[dict, bytes]]:
        """This step's ``kind`` message from each of ``robots``, until every one came (lock-step)
        or ``share`` of the step's period has passed (real time); a robot that has said nothing
        for ``deadline`` seconds by then is silent. Other messages are dropped (a malformed one
        with a log line)."""
        inbox = self.link.messages if kind == "message" else self.link.answers
        want, got = set(robots.tolist()), {}
        if self.period is None:
            until = time.monotonic() + self.deadline
        else:
            until = self._tick + share * self.period
        while want - set(got):
            sample = inbox.get(max(0.0, until - time.monotonic()))
            if sample is None:
                break
            where, payload = sample
            try:
                data = decode(payload, kind)
            except MessageError as err:
                log.warning("dropped a message on %s: %s", where, err)
                continue
            i = int(data["robot"])
            if where != key(self.link.mission, i, kind) or not 0 <= i < len(self.plans):
                log.warning("dropped a %s of robot %d sent on %s", kind, i, where)
                continue
            self._heard_from[i] = time.monotonic()
            if (int(data["world"]), int(data["step"])) != (self.world, self.step):
                continue  # from an earlier step or world: a late robot, or one catching up
            if i in want:
                got[i] = (data, payload)
        now = time.monotonic()
        gone = sorted(i for i in want - set(got) if now - self._heard_from[i] >= self.deadline)
        if gone:
            log.warning("robots %s silent for %g s: taken for crashed", gone, self.deadline)
            self.silent.update(gone)
        return got
