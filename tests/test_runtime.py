import json
import subprocess
import sys
import threading

import numpy as np
import pytest

from halo_vrp.errors import HaloError
from halo_vrp.online import SimConfig, simulate
from halo_vrp.online.robot.robots import Message
from halo_vrp.online.runtime import schema
from halo_vrp.online.runtime.launch import free_endpoint, robot_groups, run_mission
from halo_vrp.online.runtime.mission import Mission
from halo_vrp.online.runtime.schema import MessageError, decode, decode_message, encode

pytest.importorskip("zenoh")


def _without_times(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in ("replan_ms_mean", "replan_ms_p95")}


def _message(m=3, n=5, cells=4) -> Message:
    known = np.array([True, False, True, False, False])
    rows = (
        known, np.zeros(n, bool), np.zeros(cells), np.zeros(m, bool),
        np.full(n, -1, np.int64), np.full(n, -np.inf), np.full(n, np.inf),
    )  # fmt: skip
    return Message(1, np.array([0.5, 0.25]), np.array([2, 0]), rows, np.ones((2, 2)))


def test_a_message_comes_back_as_it_was_sent():
    sent = _message()
    got = decode_message(schema.encode_message(sent, world=0, step=3, t=0.25), 3, 5, 4)
    assert got.sender == 1 and got.plan.tolist() == [2, 0]
    assert np.array_equal(got.position, sent.position)
    assert all(np.array_equal(a, b) for a, b in zip(got.rows, sent.rows, strict=True))
    assert np.array_equal(got.known_xy, sent.known_xy)


@pytest.mark.parametrize(
    "payload",
    [b"", b"\x00garbage\xff", b"\x92\x01\x02", encode("hello", robot=2)],
    ids=["empty", "garbage", "not a map", "another kind"],
)
def test_what_is_not_a_message_is_one_clear_error(payload):
    with pytest.raises(MessageError):
        decode(payload, "message")


def test_another_schema_version_or_a_wrong_field_is_refused(monkeypatch):
    payload = encode("hello", robot=2)
    monkeypatch.setattr(schema, "SCHEMA", schema.SCHEMA + 1)
    with pytest.raises(MessageError, match="schema version"):
        decode(payload, "hello")
    monkeypatch.undo()
    with pytest.raises(MessageError, match="sender 7 of 3 robots"):
        m = _message()
        bad = Message(7, m.position, m.plan, m.rows, m.known_xy)
        decode_message(schema.encode_message(bad, 0, 0, 0.0), 3, 5, 4)
    with pytest.raises(MessageError, match="'coverage' has 4 entries"):
        decode_message(schema.encode_message(_message(), 0, 0, 0.0), 3, 5, 9)


def test_robot_groups_cover_the_fleet_in_order():
    assert robot_groups(10, 3) == [(0, 2), (3, 6), (7, 9)]
    assert robot_groups(2, 5) == [(0, 0), (1, 1)]


def test_a_mission_file_round_trips_and_bad_ones_are_one_line(tmp_path):
    mission = Mission.new(SimConfig(3, 12, seed=2), "own-route", name="m-1")
    mission.write(tmp_path / "m.json")
    back = Mission.read(tmp_path / "m.json")
    assert back.config == mission.config and np.array_equal(back.roster, mission.roster)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(HaloError, match="mission file"):
        Mission.read(tmp_path / "bad.json")


def _spam(endpoint: str, name: str, stop: threading.Event) -> None:
    """Garbage and a wrong schema version on robot keys, until ``stop``."""
    from halo_vrp.online.runtime.transport import open_session

    session = open_session(endpoint)
    wrong = encode("hello", robot=0).replace(b"\x01", b"\x02", 1)  # schema 1 -> 2
    while not stop.wait(0.05):
        for topic in ("obs", "message", "inbox", "answer"):
            session.put(schema.key(name, 0, topic), b"\x00garbage")
            session.put(schema.key(name, 1, topic), wrong)
    session.close()


@pytest.mark.slow
def test_a_lockstep_mission_over_zenoh_is_the_simulation(tmp_path):
    """Three robot processes and the world on loopback, garbage on the robots' keys."""
    from halo_vrp.online.runtime.transport import open_session
    from halo_vrp.online.runtime.world_node import run_world

    config = SimConfig(3, 20, hidden=0.25, comm_radius=0.3, message_loss=0.2, seed=1)
    mission = Mission.new(config, "own-route", name="ci")
    mission.write(tmp_path / "m.json")
    endpoint = free_endpoint()
    router = open_session(endpoint, mode="router", listen=True)
    robots = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "halo_vrp",
                "robot",
                "--mission",
                str(tmp_path / "m.json"),
                "--id",
                str(i),
                "--connect",
                endpoint,
            ],
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for i in range(3)
    ]
    stop = threading.Event()
    spam = threading.Thread(target=_spam, args=(endpoint, "ci", stop))
    spam.start()
    session = open_session(endpoint)
    try:
        result = run_world(mission, session, trace=True, deadline=60.0)
    finally:
        stop.set()
        spam.join()
        session.close()
        logs = [p.communicate(timeout=30)[1] for p in robots]
        router.close()
    reference = simulate(config, "own-route", trace=True)
    assert _without_times(result.to_dict()) == _without_times(reference.to_dict())
    assert result.trace.to_dict() == reference.trace.to_dict()
    assert all(p.returncode == 0 for p in robots)
    assert any("dropped a message" in log for log in logs)


@pytest.mark.slow
def test_halo_mission_writes_what_halo_simulate_writes(tmp_path):
    config = SimConfig(3, 15, seed=4)
    run_mission(Mission.new(config, "greedy"), str(tmp_path / "run.json"), processes=2)
    got = json.loads((tmp_path / "run.json").read_text())
    assert _without_times(got) == _without_times(simulate(config, "greedy").to_dict())
