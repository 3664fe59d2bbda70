import json
from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from halo_vrp.errors import HaloError
from halo_vrp.online import SimConfig, simulate
from halo_vrp.online.policies.registry import get_policy
from halo_vrp.online.result import Trace, record_frame
from halo_vrp.online.world import Scenario, World
from halo_vrp.plotting import animate_run, draw_frame
from halo_vrp.plotting.animate import (
    DONE,
    KNOWN,
    NOT_APPEARED,
    STATE_NAMES,
    UNKNOWN,
    end_time,
    frame_times,
    robot_positions,
    task_states,
)


class _FramedWorld(World):
    """A world that records knowledge frames at every step, as the hook proposed for world.py
    does (with that hook in place this records the same frames, and the repeats are skipped)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.frames = []

    def begin_step(self):
        super().begin_step()
        record_frame(self.frames, self.t, self.robots.knowledge.known, self.robots.plans)


def _framed(cfg, policy="own-route"):
    sc = Scenario.sample(cfg)
    world = _FramedWorld(cfg, get_policy(policy), beacon=True, trace=True, scenario=sc)
    out = world.run()
    return Trace(sc.tasks, sc.depots, out.waypoints, out.completions, world.frames)


@pytest.fixture(scope="module")
def plain():
    # without frames, whether or not the simulator records them
    cfg = SimConfig(num_robots=3, num_tasks=12, seed=0)
    return cfg, replace(simulate(cfg, "own-route", trace=True).trace, frames=None)


@pytest.fixture(scope="module")
def framed():
    cfg = SimConfig(num_robots=3, num_tasks=12, hidden=0.5, crash_fraction=0.34, seed=1)
    return cfg, _framed(cfg)


def _artist(ax, label):
    return next(c for c in ax.collections if c.get_label() == label)


def _plans(ax):
    return [line for line in ax.lines if line.get_gid() == "plan"]


def _counts(ax):
    return {s: len(_artist(ax, STATE_NAMES[s]).get_offsets()) for s in range(4)}


def test_frame_at_zero_has_robots_at_depots(framed):
    cfg, tr = framed
    ax = draw_frame(tr, cfg, 0.0)
    np.testing.assert_allclose(_artist(ax, "robots").get_offsets(), tr.depots)
    np.testing.assert_allclose(robot_positions(tr, 0.0), tr.depots)
    counts = _counts(ax)
    assert counts[NOT_APPEARED] == cfg.num_tasks - cfg.num_initial
    assert counts[DONE] == 0
    assert counts[UNKNOWN] + counts[KNOWN] == cfg.num_initial
    assert len(_artist(ax, "crashed").get_offsets()) == 0
    # one robot of three crashes early: by the end it is a cross, the others are home
    ax = draw_frame(tr, cfg, end_time(tr))
    assert len(_artist(ax, "crashed").get_offsets()) == cfg.num_crashing == 1
    assert len(_artist(ax, "robots").get_offsets()) == cfg.num_robots - 1
    plt.close("all")


def test_task_states_follow_completions(framed):
    cfg, tr = framed
    times = np.array([c[2] for c in tr.completions])
    assert len(times) == cfg.num_tasks
    for t in np.linspace(0.0, end_time(tr), 7):
        st = task_states(tr, cfg, t)
        done = int((times <= t).sum())
        assert (st == DONE).sum() == done
        # one hidden task appears per completion, in index order
        appeared = min(cfg.num_tasks, cfg.num_initial + done)
        assert (st != NOT_APPEARED).sum() == appeared
        assert (st[appeared:] == NOT_APPEARED).all()
        ax = draw_frame(tr, cfg, t)
        assert _counts(ax) == {s: int((st == s).sum()) for s in range(4)}
        plt.close("all")
    # the robot doing a task is there when it does it
    task, robot, t, x, y = tr.completions[len(tr.completions) // 2]
    np.testing.assert_allclose(robot_positions(tr, t)[robot], [x, y], atol=1e-7)


def test_frames_give_knowledge_and_plans(plain, framed):
    cfg, tr = framed
    assert tr.frames and tr.frames[0]["t"] == 0.0
    # every frame differs from the one before it, and is JSON
    for a, b in zip(tr.frames, tr.frames[1:], strict=False):
        assert a["t"] < b["t"] and (a["known"], a["plans"]) != (b["known"], b["plans"])
    assert json.loads(json.dumps(tr.to_dict()))["frames"] == tr.frames
    assert "frames" not in plain[1].to_dict()
    # the first robot to learn of a task learns it by seeing it, after it appeared
    st = task_states(tr, cfg, 0.0)
    assert set(np.flatnonzero(st == KNOWN)) == set(tr.frames[0]["known"])
    ax = draw_frame(tr, cfg, 0.0)
    assert len(_plans(ax)) == cfg.num_robots
    for line, plan, depot in zip(_plans(ax), tr.frames[0]["plans"], tr.depots, strict=True):
        np.testing.assert_allclose(line.get_xydata(), np.vstack([depot, tr.tasks[plan]]))
    plt.close("all")
    # without frames: appeared means known, and no plan lines
    pc, pt = plain
    st = task_states(pt, pc, 0.0)
    assert (st == KNOWN).all()
    ax = draw_frame(pt, pc, 0.0)
    assert all(len(line.get_xydata()) == 0 for line in _plans(ax))
    plt.close("all")


def test_record_frame_skips_repeats():
    frames = []
    known = np.zeros((2, 4), dtype=bool)
    known[1, 2] = True
    record_frame(frames, 0.0, known, [[2], []])
    record_frame(frames, 0.01, known, [[2], []])
    record_frame(frames, 0.02, known, [[], []])
    record_frame(None, 0.03, known, [[], []])
    assert frames == [
        {"t": 0.0, "known": [2], "plans": [[2], []]},
        {"t": 0.02, "known": [2], "plans": [[], []]},
    ]


def test_gif_is_written_and_deterministic(tmp_path, framed):
    cfg, tr = framed
    a, b = tmp_path / "a.gif", tmp_path / "b.GIF"
    assert animate_run(tr, cfg, a, fps=5, max_frames=6, dpi=40) == a
    animate_run(tr, cfg, b, fps=5, max_frames=6, dpi=40)
    with Image.open(a) as im:
        assert im.format == "GIF" and im.n_frames > 1
    assert a.read_bytes() == b.read_bytes()


def test_one_robot_no_hidden(tmp_path):
    cfg = SimConfig(num_robots=1, num_tasks=4, seed=3)
    tr = simulate(cfg, "greedy", trace=True).trace
    path = animate_run(tr, cfg, tmp_path / "one.gif", frame_dt=end_time(tr) / 4, dpi=30)
    with Image.open(path) as im:
        assert im.n_frames > 1
    st = task_states(tr, cfg, end_time(tr))
    assert (st == DONE).all()


def test_frame_times(plain):
    _, tr = plain
    end = end_time(tr)
    t = frame_times(tr, max_frames=5)
    assert len(t) == 5 and t[0] == 0.0 and np.isclose(t[-1], end)
    t = frame_times(tr, frame_dt=end / 3.5, max_frames=10)
    assert len(t) == 5 and np.isclose(t[-1], end)


def test_bad_arguments(tmp_path, plain):
    cfg, tr = plain
    gif = tmp_path / "x.gif"
    with pytest.raises(HaloError, match="fps"):
        animate_run(tr, cfg, gif, fps=0)
    with pytest.raises(HaloError, match=r"\.gif"):
        animate_run(tr, cfg, tmp_path / "x.png")
    with pytest.raises(HaloError, match="no folder"):
        animate_run(tr, cfg, tmp_path / "missing" / "x.gif")
    with pytest.raises(HaloError, match="max_frames"):
        animate_run(tr, cfg, gif, max_frames=0)
    with pytest.raises(HaloError, match="frame_dt"):
        animate_run(tr, cfg, gif, frame_dt=-1.0)
    with pytest.raises(HaloError, match="more than max_frames"):
        animate_run(tr, cfg, gif, frame_dt=1e-4)
    with pytest.raises(HaloError, match="dpi"):
        animate_run(tr, cfg, gif, dpi=0)
    with pytest.raises(HaloError, match="robots"):
        draw_frame(tr, SimConfig(num_robots=2, num_tasks=12), 0.0)
    with pytest.raises(HaloError, match="finite"):
        draw_frame(tr, cfg, float("nan"))
    assert not gif.exists()
