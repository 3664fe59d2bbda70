"""An animated GIF of one online run, from its ``Trace``.

Each frame shows, at one moment ``t``:

- every robot (a disc in its own colour) at its place interpolated from its waypoints, with its
  observation circle (radius ``obs_radius``, dashed) and its communication disc (radius
  ``comm_radius``, shaded); a crashed robot is a black cross with neither;
- a faint trail of where each robot has been;
- the depots (squares in the robot's colour);
- the tasks, by state: not yet appeared (hollow, light), appeared but known to no robot (grey),
  known to some robot (black), done (a cross in the colour of the robot that did it);
- each robot's planned route: from the robot through the tasks of its plan not yet done.

Knowledge and plans come from ``Trace.frames``. A trace without frames (the simulator did
not record them) still animates, but then every appeared task is drawn as known and no plan
lines are drawn.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless by default: robots and CI machines have no display

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from PIL import Image  # noqa: E402

from halo_vrp.errors import HaloError  # noqa: E402
from halo_vrp.online.config import SimConfig  # noqa: E402
from halo_vrp.online.result import Trace  # noqa: E402

#: Task states, as ``task_states`` returns them.
NOT_APPEARED, UNKNOWN, KNOWN, DONE = 0, 1, 2, 3
STATE_NAMES = ("not appeared", "unknown", "known", "done")


def _check(trace: Trace, config: SimConfig) -> None:
    m, n = config.num_robots, config.num_tasks
    if np.shape(trace.depots) != (m, 2) or len(trace.waypoints) != m:
        raise HaloError(f"the trace has {len(trace.depots)} robots, the config {m}")
    if np.shape(trace.tasks) != (n, 2):
        raise HaloError(f"the trace has {len(trace.tasks)} tasks, the config {n}")


def end_time(trace: Trace) -> float:
    """The last moment the trace describes: its last waypoint or completion."""
    ends = [w[-1][0] for w in trace.waypoints if w] + [c[2] for c in trace.completions]
    return float(max(ends, default=0.0))


def robot_positions(trace: Trace, t: float) -> np.ndarray:
    """Shape ``(M, 2)``: each robot's place at ``t`` (its first or last one outside its track)."""
    return _positions(
        [np.asarray(w, dtype=float).reshape(-1, 3) for w in trace.waypoints], trace, t
    )


def _positions(tracks: list[np.ndarray], trace: Trace, t: float) -> np.ndarray:
    out = np.array(trace.depots, dtype=float, copy=True)
    for i, a in enumerate(tracks):
        if len(a):
            out[i] = np.interp(t, a[:, 0], a[:, 1]), np.interp(t, a[:, 0], a[:, 2])
    return out


class _Timeline:
    """The per-task and per-robot times of a trace, for fast look-ups at any ``t``."""

    def __init__(self, trace: Trace, config: SimConfig) -> None:
        _check(trace, config)
        n, k0 = config.num_tasks, config.num_initial
        self.appear = np.full(n, np.inf)
        self.appear[:k0] = 0.0
        self.done = np.full(n, np.inf)
        self.done_by = np.full(n, -1, dtype=np.int64)
        for c, (task, robot, t, _x, _y) in enumerate(trace.completions):
            self.done[task], self.done_by[task] = t, robot
            if k0 + c < n:
                self.appear[k0 + c] = t
        self.frames = trace.frames
        if self.frames is not None:
            self.frame_t = [float(f["t"]) for f in self.frames]
            if self.frame_t != sorted(self.frame_t):
                raise HaloError("the trace's frames are not in time order")
            if any(len(f["plans"]) != config.num_robots for f in self.frames):
                raise HaloError(f"every frame needs one plan per robot ({config.num_robots})")
            self.frame_known = []
            for f in self.frames:
                mask = np.zeros(n, dtype=bool)
                mask[np.asarray(f["known"], dtype=np.int64)] = True
                self.frame_known.append(mask)
        self.tracks = [np.asarray(w, dtype=float).reshape(-1, 3) for w in trace.waypoints]
        self.crash = np.full(config.num_robots, np.inf)
        if config.num_crashing:
            # the crash times are not in the trace, but the scenario is a function of the config
            from halo_vrp.online.world import Scenario

            sc = Scenario.sample(config)
            if np.allclose(sc.depots, trace.depots) and np.allclose(sc.tasks, trace.tasks):
                self.crash = sc.crash_times

    def frame(self, t: float) -> int:
        """Index of the last frame at or before ``t``; ``-1`` when none (or no frames)."""
        if self.frames is None:
            return -1
        return bisect_right(self.frame_t, t + 1e-12) - 1

    def states(self, t: float) -> np.ndarray:
        st = np.where(self.appear <= t, UNKNOWN, NOT_APPEARED)
        if self.frames is None:
            st[st == UNKNOWN] = KNOWN
        else:
            k = self.frame(t)
            if k >= 0:
                st[self.frame_known[k] & (st == UNKNOWN)] = KNOWN
        st[self.done <= t] = DONE
        return st.astype(np.int8)

    def plans(self, t: float) -> list[list[int]]:
        m = len(self.tracks)
        k = self.frame(t)
        if k < 0:
            return [[] for _ in range(m)]
        plans = self.frames[k]["plans"]
        return [[j for j in p if self.done[j] > t] for p in plans]


def task_states(trace: Trace, config: SimConfig, t: float) -> np.ndarray:
    """Shape ``(N,)``: each task's state at ``t``, one of ``NOT_APPEARED``, ``UNKNOWN``,
    ``KNOWN``, ``DONE``.

    Without ``Trace.frames`` every appeared task counts as known.
    """
    return _Timeline(trace, config).states(t)


class _Scene:
    """The artists of one frame, built once and moved to any ``t`` by ``update``."""

    def __init__(self, trace: Trace, config: SimConfig, ax: plt.Axes) -> None:
        self.trace, self.config, self.ax = trace, config, ax
        self.line = _Timeline(trace, config)
        m = config.num_robots
        cmap = plt.get_cmap("tab20" if m > 10 else "tab10")
        self.colours = np.array([cmap(i % cmap.N) for i in range(m)])
        empty = np.zeros((0, 2))
        style = {
            NOT_APPEARED: dict(s=14, facecolors="none", edgecolors="0.75", linewidths=0.7),
            UNKNOWN: dict(s=14, c="0.6"),
            KNOWN: dict(s=14, c="black"),
            DONE: dict(s=18, marker="x", c="0.4", linewidths=1.0),
        }
        self.tasks = {
            s: ax.scatter(*empty.T, zorder=3, label=STATE_NAMES[s], **kw) for s, kw in style.items()
        }
        self.trails = [
            ax.plot([], [], color=c, lw=0.7, alpha=0.35, zorder=1, gid="trail")[0]
            for c in self.colours
        ]
        self.plan_lines = [
            ax.plot([], [], color=c, lw=1.2, alpha=0.9, zorder=2, gid="plan")[0]
            for c in self.colours
        ]
        self.obs = [
            ax.add_patch(
                Circle((0, 0), config.obs_radius, fill=False, ec=c, lw=0.6, ls="--", alpha=0.5)
            )
            for c in self.colours
        ]
        self.comm = [
            ax.add_patch(Circle((0, 0), config.comm_radius, fc=c, ec=c, lw=0.5, alpha=0.25))
            for c in self.colours
        ]
        ax.scatter(
            *np.asarray(trace.depots).T,
            marker="s",
            s=40,
            c=self.colours,
            ec="black",
            lw=0.6,
            zorder=4,
            label="depot",
        )
        self.robots = ax.scatter(
            *np.asarray(trace.depots).T, s=45, c=self.colours, ec="black", lw=0.6, zorder=5,
            label="robots",
        )  # fmt: skip
        self.crashed = ax.scatter(*empty.T, s=45, marker="X", c="black", zorder=6, label="crashed")
        self.title = ax.set_title("")
        ax.set_xlim(-0.05, 1.05)
        ax.set_ylim(-0.05, 1.05)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        handles = [*self.tasks.values(), self.robots]
        labels = [*STATE_NAMES, "robot"]
        if config.num_crashing:
            handles, labels = [*handles, self.crashed], [*labels, "crashed"]
        ax.legend(
            handles=handles, labels=labels, fontsize=7, loc="upper left",
            bbox_to_anchor=(1.01, 1.0), frameon=False,
        )  # fmt: skip

    def update(self, t: float) -> list:
        line = self.line
        st = line.states(t)
        for s, sc in self.tasks.items():
            sc.set_offsets(np.asarray(self.trace.tasks)[st == s].reshape(-1, 2))
        done = st == DONE
        self.tasks[DONE].set_color(self.colours[line.done_by[done]].reshape(-1, 4))
        pos = _positions(line.tracks, self.trace, t)
        crashed = line.crash <= t
        self.robots.set_offsets(pos[~crashed])
        self.robots.set_facecolors(self.colours[~crashed])
        self.crashed.set_offsets(pos[crashed].reshape(-1, 2))
        plans = line.plans(t)
        tasks = np.asarray(self.trace.tasks)
        for i in range(len(pos)):
            alive = not crashed[i]
            self.obs[i].center = self.comm[i].center = tuple(pos[i])
            self.obs[i].set_visible(alive)
            self.comm[i].set_visible(alive)
            tr = line.tracks[i]
            past = tr[: np.searchsorted(tr[:, 0], t, side="right"), 1:]
            trail = np.vstack([past, pos[i : i + 1]])
            self.trails[i].set_data(trail[:, 0], trail[:, 1])
            route = np.vstack([pos[i : i + 1], tasks[plans[i]]]) if alive and plans[i] else None
            if route is None:
                self.plan_lines[i].set_data([], [])
            else:
                self.plan_lines[i].set_data(route[:, 0], route[:, 1])
        counts = np.bincount(st, minlength=4)
        text = f"t = {t:.3f}   done {counts[DONE]}/{len(st)}   appeared, not done "
        text += f"{counts[KNOWN] + counts[UNKNOWN]}"
        if line.frames is not None:
            text += f" ({counts[UNKNOWN]} unknown)"
        self.title.set_text(text)
        return []


def draw_frame(trace: Trace, config: SimConfig, t: float, ax: plt.Axes | None = None) -> plt.Axes:
    """Draw the run of ``trace`` at time ``t`` (see the module docstring for what is shown).

    Parameters
    ----------
    trace
        The run, from ``simulate(config, policy, trace=True).trace``.
    config
        The run's configuration (radii, initial task count, crashes).
    t
        The moment to draw; before the start and after the end the robots stand at their first
        and last waypoints.
    ax
        Axes to draw on; a new figure's when ``None``.

    Without ``Trace.frames``, appeared tasks are drawn as known and no plans are drawn.
    The robots' scatter has the label ``"robots"`` (crashed ones: ``"crashed"``), the task
    scatters the names in ``STATE_NAMES``; plan lines have the gid ``"plan"``, trails
    ``"trail"``.
    """
    if not math.isfinite(t):
        raise HaloError(f"t must be finite, got {t}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6.6, 5.2))
    _Scene(trace, config, ax).update(float(t))
    return ax


def frame_times(trace: Trace, frame_dt: float | None = None, max_frames: int = 200) -> np.ndarray:
    """The times of the frames ``animate_run`` draws (without the held last frame)."""
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 1:
        raise HaloError(f"max_frames must be a positive integer, got {max_frames!r}")
    end = end_time(trace)
    if frame_dt is None:
        return np.linspace(0.0, end, max_frames if end > 0 else 1)
    if not (isinstance(frame_dt, int | float) and math.isfinite(frame_dt) and frame_dt > 0):
        raise HaloError(f"frame_dt must be a positive number, got {frame_dt!r}")
    n = int(math.floor(end / frame_dt + 1e-9)) + 1
    if n > max_frames:
        raise HaloError(
            f"frame_dt {frame_dt} over a run of length {end:.3f} makes {n} frames, more than "
            f"max_frames={max_frames}: raise frame_dt or max_frames"
        )
    times = frame_dt * np.arange(n)
    return times if times[-1] >= end - 1e-9 else np.append(times, end)


def _palette(colours: np.ndarray) -> Image.Image:
    """One fixed GIF palette: a grey ramp and each robot colour over white and darkened.

    Every frame is mapped onto it without dithering, so a pixel that did not change keeps its
    index and Pillow stores only what moved: a small, deterministic file.
    """
    rgb = [(g, g, g) for g in np.linspace(0, 255, 24).round().astype(int)]
    for c in np.unique(np.round(colours[:, :3], 6), axis=0):
        for a in (0.1, 0.18, 0.25, 0.35, 0.5, 0.65, 0.8, 1.0):
            rgb.append(tuple(np.round(255 * (a * c + 1 - a)).astype(int)))
        rgb.append(tuple(np.round(127 * c).astype(int)))
    rgb = list(dict.fromkeys(rgb))[:255]
    pal = Image.new("P", (1, 1))
    pal.putpalette([int(v) for col in rgb for v in col])
    return pal


class _PaletteGifWriter(PillowWriter):
    """``PillowWriter`` on one fixed palette.

    It takes each frame from the canvas ``FuncAnimation`` has just
    drawn (drawing it only if it is stale) instead of drawing it a second time.
    """

    def __init__(self, fps: float, palette: Image.Image) -> None:
        super().__init__(fps=fps)
        self.palette = palette

    def grab_frame(self, **savefig_kwargs) -> None:
        if self.fig.stale:
            self.fig.canvas.draw()
        rgba = np.asarray(self.fig.canvas.buffer_rgba())
        im = Image.fromarray(rgba[..., :3].copy(), "RGB")
        self._frames.append(im.quantize(palette=self.palette, dither=Image.Dither.NONE))


def animate_run(
    trace: Trace,
    config: SimConfig,
    path: str | Path,
    fps: float = 10,
    frame_dt: float | None = None,
    max_frames: int = 200,
    dpi: int = 80,
    progress=None,
) -> Path:
    """Write an animated GIF of the run of ``trace`` (one ``draw_frame`` per frame).

    Parameters
    ----------
    trace, config
        The run and its configuration, as for ``draw_frame``.
    path
        The ``.gif`` to write; its folder must exist.
    fps
        Frames per second of the GIF.
    frame_dt
        Simulated time between frames; ``None`` spreads ``max_frames`` frames evenly from 0 to
        the end of the run.
    max_frames
        The most frames; a ``frame_dt`` that needs more is an error.
    dpi
        Resolution (the figure is 6.6 x 5.2 inches: 528 x 416 pixels at the default 80).
    progress
        Called as ``progress(frame, frames)`` after each frame is drawn (a progress bar).

    The last frame is held for a second. Without ``Trace.frames``, appeared tasks are drawn
    as known and no plans are drawn. The same arguments give the same file, byte for byte.
    Returns ``path``.
    """
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise HaloError(f"the animation is a GIF: path must end in .gif, got {str(path)!r}")
    if not path.parent.is_dir():
        raise HaloError(f"no folder {str(path.parent)!r} to write {path.name} into")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (0 < fps <= 100):
        raise HaloError(f"fps must be a number in (0, 100], got {fps!r}")
    if isinstance(dpi, bool) or not isinstance(dpi, int | float) or not (10 <= dpi <= 600):
        raise HaloError(f"dpi must be a number in [10, 600], got {dpi!r}")
    times = frame_times(trace, frame_dt, max_frames)
    hold = max(1, round(fps))  # repeats of the last frame; Pillow merges them into one
    times = np.concatenate([times, np.full(hold, times[-1])])
    fig, ax = plt.subplots(figsize=(6.6, 5.2), dpi=dpi)
    try:
        scene = _Scene(trace, config, ax)
        fig.subplots_adjust(left=0.02, right=0.8, bottom=0.02, top=0.93)
        anim = FuncAnimation(
            fig, lambda k: scene.update(float(times[k])), frames=len(times), blit=False,
            repeat=False, cache_frame_data=False,
        )  # fmt: skip
        writer = _PaletteGifWriter(fps, _palette(scene.colours))
        anim.save(path, writer=writer, dpi=dpi, progress_callback=progress)
    finally:
        plt.close(fig)
    return path
