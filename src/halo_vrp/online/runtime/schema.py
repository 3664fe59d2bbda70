"""The messages of a mission over a network: key expressions and a versioned schema.

Every message is one MessagePack map: ``schema`` (the version, ``SCHEMA``), ``kind`` and
``fields``, each field ``[dtype, shape, bytes]`` (a numpy array's raw little-endian data,
``FIELDS`` says which). A payload that is not one, of another version or kind, or whose fields
have the wrong types or sizes for the mission raises ``MessageError``; the receiver drops it
with one log line. (MessagePack rather than numpy's ``.npz``: decoding an ``.npz`` took 1 ms,
and a step of ten robots decodes dozens.)

Key expressions, under ``halo/<mission>/``:

- ``robot/<id>/obs``: world to robot, what robot ``<id>`` observes this step;
- ``robot/<id>/message``: robot to world, what it sends its neighbours (the world's radio
  forwards it to the robots within ``comm_radius``);
- ``robot/<id>/inbox``: world to robot, the messages that reached it this step;
- ``robot/<id>/answer``: robot to world, its plan and intent after deciding;
- ``robot/<id>/hello``: robot to world, robot ``<id>`` is listening (repeated until the world
  starts);
- ``world/end``: world to every robot, the mission is over.
"""

from __future__ import annotations

import msgpack
import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.online.robot.knowledge import CARRIED
from halo_vrp.online.robot.message import Message

SCHEMA = 1

# field -> (numpy dtype kind, number of dimensions); every kind also carries world and step
_HEAD = {"world": ("i", 0), "step": ("i", 0), "t": ("f", 0), "robot": ("i", 0)}
_ROWS = {
    "known": ("b", 1),
    "known_done": ("b", 1),
    "coverage": ("f", 1),
    "known_crashed": ("b", 1),
    "claim_by": ("i", 1),
    "claim_t": ("f", 1),
    "done_t": ("f", 1),
}
FIELDS: dict[str, dict[str, tuple[str, int]]] = {
    "obs": {
        **_HEAD,
        "position": ("f", 1),
        "reached": ("i", 1),
        "reached_t": ("f", 1),
        "task_ids": ("i", 1),
        "task_states": ("i", 1),
        "task_xy": ("f", 2),
        "robot_ids": ("i", 1),
        "robot_xy": ("f", 2),
        "trace": ("b", 0),
    },
    "message": {**_HEAD, "position": ("f", 1), "plan": ("i", 1), **_ROWS, "known_xy": ("f", 2)},
    "inbox": {**_HEAD, "lengths": ("i", 1), "blob": ("u", 1)},
    "answer": {
        **_HEAD,
        "plan": ("i", 1),
        "home": ("b", 0),
        "explore": ("b", 1),
        "roams": ("b", 0),
        "wait": ("f", 1),
        "lost": ("i", 1),
        "news": ("i", 0),
        "replan_ms": ("f", 1),
        "known": ("b", 1),
    },
    "hello": {"robot": ("i", 0)},
    "end": {"world": ("i", 0)},
}
assert tuple(_ROWS) == CARRIED
_DTYPES = {"i": np.int64, "f": np.float64, "b": np.bool_, "u": np.uint8}


class MessageError(HaloError):
    """A payload that is not a message of this schema (one line: what is wrong)."""


def key(mission: str, robot: int | str, topic: str) -> str:
    """The key expression of robot ``robot``'s ``topic`` (``*`` for every robot)."""
    return f"halo/{mission}/robot/{robot}/{topic}"


def end_key(mission: str) -> str:
    return f"halo/{mission}/world/end"


def encode(kind: str, **fields) -> bytes:
    """One message of ``kind`` with ``fields`` (every field of ``FIELDS[kind]``)."""
    packed = {}
    for name, (kind_char, _) in FIELDS[kind].items():
        a = np.asarray(fields[name], dtype=_DTYPES[kind_char])
        packed[name] = [a.dtype.str, list(a.shape), a.tobytes()]
    return msgpack.packb({"schema": SCHEMA, "kind": kind, "fields": packed})


def decode(payload: bytes, kind: str) -> dict[str, np.ndarray]:
    """The fields of a ``kind`` message; ``MessageError`` for anything else."""
    try:
        doc = msgpack.unpackb(payload)
    except (ValueError, msgpack.UnpackException) as err:
        raise MessageError(f"not a halo message ({type(err).__name__})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("schema"), int):
        raise MessageError("not a halo message (no schema version)")
    if doc["schema"] != SCHEMA:
        raise MessageError(f"schema version {doc['schema']}, expected {SCHEMA}")
    if doc.get("kind") != kind or not isinstance(doc.get("fields"), dict):
        raise MessageError(f"a {doc.get('kind')!s} message where {kind!r} was expected")
    data = {}
    for name, (kind_char, ndim) in FIELDS[kind].items():
        try:
            dtype, shape, raw = doc["fields"][name]
            value = np.frombuffer(raw, dtype=np.dtype(_DTYPES[kind_char]).newbyteorder("<"))
            value = value.reshape([int(k) for k in shape])
        except (KeyError, TypeError, ValueError) as err:
            raise MessageError(f"{kind} message: field {name!r} unreadable ({err})") from None
        if dtype != np.dtype(_DTYPES[kind_char]).str or value.ndim != ndim:
            raise MessageError(f"{kind} message: {name!r} is {dtype}{list(value.shape)}")
        data[name] = value
    return data


def encode_message(msg: Message, world: int, step: int, t: float) -> bytes:
    """A robot's ``Message`` as a payload."""
    rows = dict(zip(CARRIED, msg.rows, strict=True))
    return encode(
        "message", world=world, step=step, t=t, robot=msg.sender, position=msg.position,
        plan=msg.plan, known_xy=msg.known_xy, **rows,
    )  # fmt: skip


def decode_message(payload: bytes, m: int, n: int, cells: int) -> Message:
    """A payload as a ``Message`` of a mission of ``m`` robots, ``n`` tasks and ``cells``
    cells; ``MessageError`` where a size or id does not fit the mission."""
    data = decode(payload, "message")
    sizes = {"known_crashed": m, "coverage": cells}
    for name in CARRIED:
        if data[name].shape != (sizes.get(name, n),):
            raise MessageError(f"message: {name!r} has {data[name].shape[0]} entries")
    sender, plan = int(data["robot"]), data["plan"]
    known = int(data["known"].sum())
    if not 0 <= sender < m or data["position"].shape != (2,):
        raise MessageError(f"message: sender {sender} of {m} robots")
    if data["known_xy"].shape != (known, 2) or ((plan < 0) | (plan >= n)).any():
        raise MessageError("message: task positions or plan do not fit the mission")
    rows = tuple(data[name] for name in CARRIED)
    return Message(sender, data["position"], plan.astype(np.int64), rows, data["known_xy"])
