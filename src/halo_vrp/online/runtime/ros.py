"""Each robot's plan as a ROS 2 ``nav_msgs/Path``, on the key ``rmw_zenoh`` gives the topic.

A ROS 2 system running ``rmw_zenoh`` on the same router hears the plans on
``/halo/<mission>/robot_<id>/plan``: the key is ``<domain>/<topic>/<type>/<type hash>``
(``rmw_zenoh``'s data key), the payload the message's CDR, and the attachment what
``rmw_zenoh`` reads beside it (sequence number, source time in ns, a 16-byte source id). The
CDR and the type hash (RIHS01) are the ``rosbags`` package's, which has the standard message
types without a ROS 2 install. Liveliness tokens in ``rmw_zenoh``'s graph format announce a
node ``/halo/<mission>/robot_<id>`` and its publisher of the topic, so that ROS 2's graph
(``ros2 topic list``, rviz's topic list) finds it. Written after ``rmw_zenoh``'s source and
checked here by decoding what was sent; not against a ROS 2 install (this project's machines
have none).
"""

from __future__ import annotations

import hashlib
import struct
from functools import cache

import numpy as np

DISTRO_TYPES = "ROS2_JAZZY"
PATH = "nav_msgs/msg/Path"
PATH_TYPE = "nav_msgs::msg::dds_::Path_"  # the type's name in rmw_zenoh's keys
# rmw_zenoh writes only the QoS fields that differ from the default profile (reliable,
# volatile, keep the last 10), which is how the plans are published
DEFAULT_QOS = "::,:,:,:,,"


@cache
def _types():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(getattr(Stores, DISTRO_TYPES))


def path_topic(mission: str, robot: int) -> str:
    return f"/halo/{mission}/robot_{robot}/plan"


def path_key(mission: str, robot: int, domain: int = 0) -> str:
    """``rmw_zenoh``'s data key of robot ``robot``'s plan topic."""
    topic = path_topic(mission, robot)[1:]  # the key has no leading slash
    return f"{domain}/{topic}/{PATH_TYPE}/{_types().hash_rihs01(PATH)}"


def graph_tokens(mission: str, robot: int, zid: str, domain: int = 0) -> list[str]:
    """The liveliness keys that tell ``rmw_zenoh``'s graph of robot ``robot``'s plan topic: its
    node ``/halo/<mission>/robot_<id>`` (``NN``) and the node's publisher of it (``MP``), for
    the Zenoh session ``zid``.

    A key is ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/
    <node>``, then for a publisher ``/<topic>/<type>/<type hash>/<qos>``, every ``/`` inside a
    name written ``%``. Ids only need to be unique within the session.
    """
    node, publisher = 2 * robot, 2 * robot + 1
    names = f"%/%halo%{mission}/robot_{robot}"  # the enclave "/", the namespace, the name
    head = f"@ros2_lv/{domain}/{zid}/{node}"
    topic = path_topic(mission, robot).replace("/", "%")
    return [
        f"{head}/{node}/NN/{names}",
        f"{head}/{publisher}/MP/{names}/{topic}/{PATH_TYPE}/{_types().hash_rihs01(PATH)}/"
        f"{DEFAULT_QOS}",
    ]


def encode_path(points: np.ndarray, t: float, frame: str = "map") -> bytes:
    """The CDR of a ``nav_msgs/Path`` through ``points`` (shape ``(k, 2)``), stamped ``t``
    seconds (mission time)."""
    ts = _types()
    m = ts.types
    sec = int(np.floor(t))
    header = m["std_msgs/msg/Header"](
        stamp=m["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9))),
        frame_id=frame,
    )
    still = m["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    poses = [
        m["geometry_msgs/msg/PoseStamped"](
            header=header,
            pose=m["geometry_msgs/msg/Pose"](
                position=m["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
                orientation=still,
            ),
        )
        for x, y in points
    ]
    return bytes(ts.serialize_cdr(m[PATH](header=header, poses=poses), PATH))


def decode_path(payload: bytes) -> np.ndarray:
    """The points (shape ``(k, 2)``) of a ``nav_msgs/Path`` CDR."""
    msg = _types().deserialize_cdr(payload, PATH)
    return np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses]).reshape(-1, 2)


def attachment(sequence: int, source_ns: int, source: str) -> bytes:
    """What ``rmw_zenoh`` reads beside a message: two little-endian int64s and the source's
    16-byte id with its length (Zenoh's serialization of a byte vector)."""
    gid = hashlib.blake2b(source.encode(), digest_size=16).digest()
    return struct.pack("<qqB", sequence, source_ns, len(gid)) + gid
