"""A robot process: the robot side of some robots of a mission, over Zenoh.

It keeps one ``Robots`` (every robot's rows; its own ones live, each other one holding what
that robot last sent) and answers the world step by step: observations in, the message to the
neighbours out; the neighbours' messages in, the plan and intent out.
"""

from __future__ import annotations

import logging
import resource
import sys

import numpy as np

from halo_vrp.kernels import use_ahead_of_time
from halo_vrp.online.policies.registry import get_policy
from halo_vrp.online.robot.robots import Robots
from halo_vrp.online.robot.warm import warm_up
from halo_vrp.online.runtime import JOIN_S
from halo_vrp.online.runtime.mission import Mission
from halo_vrp.online.runtime.ros import attachment, encode_path, graph_tokens, path_key
from halo_vrp.online.runtime.schema import (
    MessageError,
    decode,
    decode_message,
    encode,
    encode_message,
    end_key,
    key,
)
from halo_vrp.online.runtime.transport import Inbox, open_session, publisher

log = logging.getLogger("halo.robot")
HELLO_EVERY_S = 0.2


class RobotNode:
    """The robots ``ids`` of ``mission``, planning with its policy (module docstring)."""

    def __init__(self, mission: Mission, ids: list[int], session) -> None:
        self.mission, self.ids, self.session = mission, ids, session
        cfg = mission.config
        self.policy = get_policy(mission.policy)
        warm_up(self.policy)  # before the hello: the first step is not spent compiling
        self.answers = {i: publisher(session, key(mission.name, i, "answer")) for i in ids}
        self.sent = {i: publisher(session, key(mission.name, i, "message")) for i in ids}
        # each plan also as a ROS 2 nav_msgs/Path, for a ROS 2 system on the same router
        self.paths = {i: publisher(session, path_key(mission.name, i)) for i in ids}
        zid = str(session.info.zid())
        self._graph = [  # held for the session: ROS 2's graph lists the plan topics meanwhile
            session.liveliness().declare_token(token)
            for i in ids
            for token in graph_tokens(mission.name, i, zid)
        ]
        self._path_sent: dict[int, tuple[tuple, int]] = {}  # robot -> its last plan, how many
        keys = [key(mission.name, i, topic) for i in ids for topic in ("obs", "inbox")]
        self.inbox = Inbox(session, [*keys, end_key(mission.name)])
        self.sides: dict[int, Robots] = {}  # world -> its robot side
        self.step: tuple[int, int] | None = None
        self.trace = False
        self.cells = None
        self._m, self._n = cfg.num_robots, cfg.num_tasks
        self._reset_step()

    def hello(self) -> None:
        """Tell the world these robots listen."""
        for i in self.ids:
            self.session.put(key(self.mission.name, i, "hello"), encode("hello", robot=i))

    def _reset_step(self) -> None:
        self.awake: list[int] = []  # own robots observed this step, ascending
        self.heard: dict[int, list] = {}
        self.news: dict[int, int] = {}
        self.lost: dict[int, list[int]] = {}

    def run(self, idle_timeout: float) -> None:
        """Say hello until the world speaks (for ``JOIN_S`` at most: it waits as long for the
        other robots), then serve it until it ends the mission (or says nothing for
        ``idle_timeout`` seconds)."""
        quiet = 0.0
        while True:
            started = self.step is not None
            sample = self.inbox.get(idle_timeout if started else HELLO_EVERY_S)
            if sample is None:
                quiet += HELLO_EVERY_S
                if started or quiet >= JOIN_S:
                    waited = idle_timeout if started else JOIN_S
                    log.warning("no word from the world in %g s: stopping", waited)
                    return
                self.hello()
                continue
            where, payload = sample
            if where == end_key(self.mission.name):
                return
            topic = where.rsplit("/", 1)[-1]
            try:
                data = decode(payload, topic)
                if topic == "obs":
                    self._observe(data)
                else:
                    self._hear(data)
            except MessageError as err:
                log.warning("dropped a message on %s: %s", where, err)

    def _side(self, world: int) -> Robots:
        """World ``world``'s robot side; the world before it is over and let go."""
        if world not in self.sides:
            cfg = self.mission.config
            self.sides = {
                world: Robots(cfg, self.policy, self.mission.fleet_depots, beacon=world == 0)
            }
        return self.sides[world]

    def _observe(self, data: dict) -> None:
        world, step, i, t = (
            int(data["world"]),
            int(data["step"]),
            int(data["robot"]),
            float(data["t"]),
        )
        if i not in self.answers or world not in (0, 1):
            raise MessageError(f"obs for robot {i} of world {world}")
        if (world, step) != self.step:
            self.step = (world, step)
            self._reset_step()
        self.trace = bool(data["trace"])
        side = self._side(world)
        if len(data["reached"]):
            side.reached(i, data["reached"].tolist(), data["reached_t"].tolist())
        news = side.news
        ids = data["task_ids"]
        tasks = (np.full(len(ids), i, np.int64), ids, data["task_states"], data["task_xy"])
        others = None
        if side.watches_robots:
            js = data["robot_ids"]
            others = (np.full(len(js), i, np.int64), js, data["robot_xy"])
        side.sense(t, np.array([i]), data["position"][None], tasks, others)
        self.news[i] = side.news - news
        self.lost[i] = [j for _, j in side.targets_lost]
        side.targets_lost.clear()
        self.awake.append(i)
        self.sent[i].put(encode_message(side.message(i), world, step, t))

    def _hear(self, data: dict) -> None:
        world, step, i = int(data["world"]), int(data["step"]), int(data["robot"])
        if (world, step) != self.step or i not in self.awake:
            return  # an earlier step's, in real time: that step is over
        side = self.sides[world]
        blob, lengths = data["blob"].tobytes(), data["lengths"]
        ends = np.cumsum(lengths)
        cells = len(side.grid)
        messages = []
        for a, b in zip(ends - lengths, ends, strict=True):
            try:
                messages.append(decode_message(blob[a:b], self._m, self._n, cells))
            except MessageError as err:
                log.warning("robot %d dropped a neighbour's message: %s", i, err)
        self.heard[i] = messages
        if len(self.heard) == len(self.awake):
            self._decide(world, float(data["t"]))

    def _decide(self, world: int, t: float) -> None:
        """Every robot observed this step has its messages: merge, decide, answer."""
        side, step = self.sides[world], self.step[1]
        awake = sorted(self.awake)
        for i in awake:
            news = side.news
            side.hear(i, t, self.heard[i])
            self.news[i] += side.news - news
            self.lost[i] += [j for _, j in side.targets_lost]
            side.targets_lost.clear()
        side.decide(np.array(awake, dtype=np.int64), t)
        made = side.replan_ms[len(side.replan_ms) - len(side.replanned) :]
        times = dict(zip(side.replanned, made, strict=True))
        cells = len(side.grid)
        for i in awake:
            todo = side.explore(i, t)
            payload = encode(
                "answer", world=world, step=step, t=t, robot=i, plan=side.plans[i],
                home=bool(side.going_home[i]), explore=np.zeros(cells, bool) if todo is None
                else todo, roams=todo is not None, wait=side.wait_point(i), lost=self.lost[i],
                news=self.news[i], replan_ms=[times[i]] if i in times else [],
                known=side.known[i] if self.trace else np.zeros(0, bool),
            )  # fmt: skip
            self.answers[i].put(payload)
            self._send_path(side, i, t)

    def _send_path(self, side: Robots, i: int, t: float) -> None:
        """Robot ``i``'s plan as a ``nav_msgs/Path`` (from where it is through its tasks),
        when it changed."""
        plan = tuple(side.plans[i])
        last, sent = self._path_sent.get(i, ((), 0))
        if sent and last == plan:
            return
        self._path_sent[i] = plan, sent + 1  # rmw_zenoh's sequence number counts per publisher
        points = np.vstack([side.pos[i][None], side.task_xy[list(plan)].reshape(-1, 2)])
        extra = attachment(sent + 1, int(t * 1e9), f"{self.mission.name}/{i}")
        self.paths[i].put(encode_path(points, t), attachment=extra)


def run_robots(mission_path: str, ids: list[int], endpoint: str, idle_timeout: float = 60.0):
    """``halo robot``: serve robots ``ids`` of the mission in ``mission_path``."""
    logging.basicConfig(format=f"halo robot {ids[0]}-{ids[-1]}: %(message)s")
    # the robot's kernels built ahead of time: this process never loads numba (halo_vrp.kernels)
    use_ahead_of_time()
    mission = Mission.read(mission_path)
    session = open_session(endpoint)
    try:
        node = RobotNode(mission, ids, session)
        node.hello()  # the world starts once every robot is listening
        node.run(idle_timeout)
    finally:
        session.close()
    who = f"robot {ids[0]}" if len(ids) == 1 else f"robots {ids[0]}-{ids[-1]}"
    print(f"{who}: done, peak memory {peak_mib():.0f} MiB", file=sys.stderr)


def peak_mib() -> float:
    """This process's peak resident memory, MiB: Linux's ``VmHWM``, which starts afresh with
    the program (``ru_maxrss`` keeps the high-water mark of the parent it was forked from:
    robots started by a 2 GB benchmark process all reported 2,289 MiB)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
