"""On board: a mission's world and robots as processes that talk over Zenoh.

The robot side (``halo_vrp.online.robot``) runs unchanged in a robot process
(``robot_node``); the world process (``world_node``) drives it through a stand-in
(``stand_in.RemoteRobots``) that turns each step into messages (``schema``). ``launch``
starts a whole mission on loopback. Needs the ``onboard`` extra (Zenoh, MessagePack).
"""

DEADLINE_S = 10.0  # how long the world waits for a robot's message or answer, a phase
# how long the world waits for its robots to say hello, and they for it to start: a robot
# compiles its kernels first, on a fresh install 25 s (own-route) to 75 s (halo) on one core
# (robot.warm.warm_up)
JOIN_S = 300.0
