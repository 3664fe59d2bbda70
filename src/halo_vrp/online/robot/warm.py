"""A robot compiles what it runs before its mission starts."""

from __future__ import annotations

import numpy as np

from halo_vrp.online.config import ACTIVE, SimConfig
from halo_vrp.online.contract import Policy
from halo_vrp.online.robot.robots import Robots


def warm_up(policy: Policy) -> None:
    """Compile what the robot side runs, on a toy mission of two robots and four tasks: the
    policy's plans (``Policy.warm_up``) and the merge of a neighbour's message.

    A robot process does this before it says hello: with numba's cache empty (a fresh install)
    compiling takes 25 s (``own-route``) to 75 s (``halo``) on one core, and a robot that
    spent its first step on it would have been taken for crashed.
    """
    policy.warm_up()
    depots = np.array([[0.2, 0.2], [0.3, 0.2]])
    robots = Robots(SimConfig(2, 4), policy, depots, beacon=True)
    ids, where = np.arange(4), np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9], [0.4, 0.4]])
    for i in range(2):
        who = np.full(4, i)
        others = (who[:1], np.array([1 - i]), depots[[1 - i]]) if robots.watches_robots else None
        robots.sense(0.0, who[:1], depots[[i]], (who, ids, np.full(4, ACTIVE), where), others)
    messages = [robots.message(i) for i in range(2)]
    for i in range(2):
        robots.hear(i, 0.0, [messages[1 - i]])
    robots.decide(np.arange(2), 0.0)
