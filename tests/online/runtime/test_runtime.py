import json
import subprocess
import sys
import threading

import numpy as np
import pytest

from halo_vrp.errors import HaloError
from halo_vrp.online import SimConfig, simulate
from halo_vrp.online.policies.registry import get_policy
from halo_vrp.online.robot.message import Message
from halo_vrp.online.robot.warm import warm_up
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


@pytest.mark.parametrize("name", ["halo", "roster", "halo-local", "own-route", "greedy", "cbba"])
def test_the_robot_warm_up_leaves_no_trace_in_the_policy(name):
    # a robot process runs a toy mission before its first step: the real one must not differ
    config = SimConfig(4, 20, hidden=0.25, seed=1)
    warmed = get_policy(name)
    warm_up(warmed)
    after, fresh = (simulate(config, p).to_dict() for p in (warmed, get_policy(name)))
    assert _without_times(after) == _without_times(fresh)


def test_robot_groups_cover_the_fleet_in_order():
    assert robot_groups(10, 3) == [(0, 2), (3, 6), (7, 9)]
    assert robot_groups(2, 5) == [(0, 0), (1, 1)]


def test_a_mission_file_round_trips_and_bad_ones_are_one_line(tmp_path):
    mission = Mission.new(SimConfig(3, 12, seed=2), "own-route", name="m-1")
    mission.write(tmp_path / "m.json")
    back = Mission.read(tmp_path / "m.json")
    assert back.config == mission.config and np.array_equal(back.fleet_depots, mission.fleet_depots)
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


def test_the_plan_topic_is_announced_as_rmw_zenohs_graph_reads_it():
    from halo_vrp.online.runtime.ros import graph_tokens, path_key, path_topic

    node, pub = (t.split("/") for t in graph_tokens("ci", 2, "5e1f"))
    # rmw_zenoh drops a token with fewer parts or an empty one
    assert len(node) == 9 and len(pub) == 13 and all(node) and all(pub)
    assert node[0] == pub[0] == "@ros2_lv" and (node[5], pub[5]) == ("NN", "MP")
    assert node[3] == node[4] == pub[3] != pub[4]  # the node's id, the publisher's own
    assert node[6:9] == pub[6:9] == ["%", "%halo%ci", "robot_2"]
    assert pub[9].replace("%", "/") == path_topic("ci", 2)
    assert "/".join([pub[1], pub[9][1:].replace("%", "/"), *pub[10:12]]) == path_key("ci", 2)
    qos = pub[12].split(":")  # reliability, durability, history, deadline, lifespan, liveliness
    assert [len(q.split(",")) for q in qos] == [1, 1, 2, 2, 2, 3]


@pytest.mark.slow
def test_a_lockstep_mission_over_zenoh_is_the_simulation(tmp_path):
    """Three robot processes and the world on loopback, garbage on the robots' keys."""
    from halo_vrp.online.runtime.ros import DEFAULT_QOS, decode_path, path_key
    from halo_vrp.online.runtime.transport import Inbox, open_session
    from halo_vrp.online.runtime.world_node import run_world
    from halo_vrp.online.world import Scenario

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
    plans = Inbox(session, path_key("ci", 2))  # robot 2's plans, as ROS 2 would hear them
    graph: set[str] = set()  # and what ROS 2's graph hears of the robots (tokens, once)
    announced = session.liveliness().declare_subscriber(
        "@ros2_lv/0/**", lambda s: graph.add(str(s.key_expr)), history=True
    )
    try:
        result, _ = run_world(mission, session, trace=True, deadline=60.0)
    finally:
        stop.set()
        spam.join()
        announced.undeclare()
        session.close()
        logs = [p.communicate(timeout=30)[1] for p in robots]
        router.close()
    reference = simulate(config, "own-route", trace=True)
    assert _without_times(result.to_dict()) == _without_times(reference.to_dict())
    assert result.trace.to_dict() == reference.trace.to_dict()
    assert all(p.returncode == 0 for p in robots)
    assert any("not a halo message" in log for log in logs)  # the garbage
    assert any("schema version 2, expected 1" in log for log in logs)  # the other version
    tasks, heard = Scenario.sample(config).tasks, 0
    while (sample := plans.get(0.0)) is not None:
        points = decode_path(sample[1])
        # from where robot 2 was, through tasks of the mission
        assert all(np.isclose(tasks, p).all(axis=1).any() for p in points[1:])
        heard += len(points) > 1
    assert heard > 0
    assert sum("/MP/" in k and k.endswith(f"/{DEFAULT_QOS}") for k in graph) == 3
    assert sum("/NN/" in k for k in graph) == 3


def _robot(path, i, endpoint):
    cmd = [sys.executable, "-m", "halo_vrp", "robot", "--mission", str(path), "--id", str(i),
           "--connect", endpoint]  # fmt: skip
    return subprocess.Popen(cmd, stderr=subprocess.DEVNULL)


@pytest.mark.slow
def test_a_killed_robot_process_is_a_crash_and_a_restarted_one_rejoins(tmp_path, caplog):
    from halo_vrp.online.runtime.transport import Inbox, open_session
    from halo_vrp.online.runtime.world_node import run_world

    config = SimConfig(3, 20, comm_radius=0.3, seed=1)
    mission = Mission.new(config, "own-route", name="faults")
    mission.write(tmp_path / "m.json")
    endpoint = free_endpoint()
    router = open_session(endpoint, mode="router", listen=True)
    procs = {i: _robot(tmp_path / "m.json", i, endpoint) for i in range(3)}
    session = open_session(endpoint)
    clock = Inbox(session, schema.key("faults", 0, "obs"))

    def saboteur():  # kill -9 robot 1 at t >= 0.5, start it again at t >= 0.8
        stage = 0
        while stage < 2 and (sample := clock.get(30.0)) is not None:
            t = float(decode(sample[1], "obs")["t"])
            if stage == 0 and t >= 0.5:
                procs[1].kill()
                stage = 1
            elif stage == 1 and t >= 0.8:
                procs[1] = _robot(tmp_path / "m.json", 1, endpoint)
                stage = 2

    thread = threading.Thread(target=saboteur)
    thread.start()
    try:
        with caplog.at_level("WARNING", logger="halo.world"):
            result, _ = run_world(mission, session, deadline=2.0)
    finally:
        thread.join()
        session.close()
        for p in procs.values():
            p.wait(timeout=30)
        router.close()
    assert result.tasks_completed == 20 and result.complete
    assert "robots [1] silent for 2 s: taken for crashed" in caplog.text
    assert "robot 1 rejoined" in caplog.text


@pytest.mark.slow
def test_a_real_time_mission_completes():
    from halo_vrp.online.runtime.transport import open_session
    from halo_vrp.online.runtime.world_node import run_world

    mission = Mission.new(SimConfig(3, 15, seed=4), "greedy", name="rt")
    endpoint = free_endpoint()
    router = open_session(endpoint, mode="router", listen=True)
    procs = [
        subprocess.Popen([sys.executable, "-m", "halo_vrp", "robot", "--mission", str(path),
                          "--ids", "0-2", "--connect", endpoint], stderr=subprocess.DEVNULL)
        for path in [_written(mission)]
    ]  # fmt: skip
    session = open_session(endpoint)
    try:
        result, latency = run_world(mission, session, hz=50.0)
    finally:
        session.close()
        procs[0].wait(timeout=30)
        router.close()
    assert result.tasks_completed == 15 and result.complete
    assert len(latency) > 0


def _written(mission: Mission):
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp()) / "m.json"
    mission.write(path)
    return path


@pytest.mark.slow
def test_halo_mission_writes_what_halo_simulate_writes(tmp_path):
    config = SimConfig(3, 15, seed=4)
    run_mission(
        Mission.new(config, "greedy"), str(tmp_path / "run.json"), processes=2, hz=None,
        trace_path=str(tmp_path / "trace.json"),
    )  # fmt: skip
    got = json.loads((tmp_path / "run.json").read_text())
    reference = simulate(config, "greedy", trace=True)
    assert _without_times(got) == _without_times(reference.to_dict())
    assert json.loads((tmp_path / "trace.json").read_text()) == reference.trace.to_dict()
