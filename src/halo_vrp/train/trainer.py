"""The training loop: instances drawn on the fly, REINFORCE, validation, logs and checkpoints.

Every step draws its instances and its allocation samples from generators seeded by
``(seed, step)`` alone, so a run's randomness does not depend on its history: a run resumed
from a checkpoint (model, optimizer and step) continues exactly as the uninterrupted one.

Outputs in ``out_dir``: ``config.json``, ``log.csv`` (one row every ``val_every`` steps),
``tb/`` (TensorBoard, when installed), ``checkpoint.pt`` (training state, every
``ckpt_every`` steps), ``best.pt`` (model with the best mean of the two validation makespans,
centre depot and one depot per robot) and
``final.pt`` (model after the last step).

Under ``torchrun`` (``halo_vrp.train.distributed``) each of the ``W`` ranks draws
``batch_size / W`` instances per step from ``(seed, step, rank)``, the gradients are averaged
across ranks, and rank 0 alone validates, logs and writes these files; the logged training
makespan and loss are the means over every rank's instances. A resumed run reads its
checkpoint on rank 0 and sends it to the others, so every rank restarts from the same step.
"""

from __future__ import annotations

import copy
import csv
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from halo_vrp.allocator.model import (
    FORMAT,
    FORMAT_VERSION,
    HaloNet,
    load_network,
    model_from_checkpoint,
    save_model,
)
from halo_vrp.allocator.policy import greedy_lengths, log_probs, sample_assignments
from halo_vrp.errors import HaloError
from halo_vrp.routing.base import route_allocation
from halo_vrp.train.config import RECIPES, TrainConfig
from halo_vrp.train.curriculum import sample_batch
from halo_vrp.train.distributed import Place, current_place, on_device, unwrap, wrap
from halo_vrp.train.reinforce import reinforce_loss
from halo_vrp.train.views import sample_views

CHECKPOINT_FORMAT = "halo_vrp.train"
CHECKPOINT_VERSION = 1
LOG_FIELDS = (
    "step",
    "instances",
    "train_makespan",
    "val_centre",
    "val_multi",
    "loss",
    "wall_s",
    "instances_per_s",
)
VAL_SEED = 20240601  # the validation sets are the same for every run


def _validation_sets(cfg: TrainConfig) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(VAL_SEED)
    n, m, v = cfg.num_tasks, cfg.num_robots, cfg.val_size
    tasks = rng.random((v, n, 2))
    centre = np.full((v, m, 2), 0.5)
    tasks_multi = rng.random((v, n, 2))
    own = rng.random((v, m, 2))
    if cfg.instances == "local-views":  # select on the instances being trained for
        views = sample_views(rng, v, fleets=(4,), task_counts=(20,), robot_radii=(0.3,))
        return {"val_centre": (tasks, centre, centre), "val_multi": views}
    return {"val_centre": (tasks, centre, centre), "val_multi": (tasks_multi, own, own)}


def _router():
    from halo_vrp.routing.numba_router import NumbaRouter

    return NumbaRouter(kicks=0)  # local search only: cheap, and the ranking is what counts


def train_step(
    model, optimizer, cfg: TrainConfig, step: int, router, place: Place | None = None
) -> tuple[float, float]:
    """One REINFORCE step on the batch of ``step``; returns (mean sampled makespan, loss) of
    this rank's share of it.

    ``model``: the network, or its ``DistributedDataParallel``
    wrapper when ``place`` has several ranks (whose backward pass averages the gradients);
    ``place``: this process's place in the run (default: the only process, on the CPU).
    """
    place = place or Place()
    rng = np.random.default_rng(place.seed(cfg.seed, step))
    b = place.share(cfg.batch_size)
    if cfg.instances == "local-views":
        tasks, starts, ends = sample_views(rng, b)
    else:
        tasks, starts, ends = sample_batch(
            rng, b, cfg.num_tasks, cfg.num_robots, cfg.schedule, step
        )
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    k, n = cfg.samples, tasks.shape[1]
    if model is unwrap(model) and place.device == "cpu":  # one process: the plain path
        logp = log_probs(model, tasks, starts, ends, load_rounds=0)  # (B, N, M)
    else:  # through the wrapper (its hooks sync the gradients); sampling and routing on the CPU
        logp = log_probs(
            unwrap(model),
            tasks,
            starts,
            ends,
            load_rounds=0,
            forward=lambda g: model(on_device(g, place.device)).cpu(),
        )
    assign = sample_assignments(logp, k, gen)  # (B, K, N)
    chosen = torch.gather(logp[:, None].expand(b, k, n, -1), 3, assign[..., None])[..., 0]
    log_prob = chosen.sum(-1)  # (B, K)
    lengths, _ = route_allocation(
        router,
        np.repeat(tasks, k, 0),
        assign.reshape(b * k, n).numpy(),
        np.repeat(starts, k, 0),
        np.repeat(ends, k, 0),
    )
    cost = torch.as_tensor(lengths.reshape(b, k, -1).max(-1), dtype=torch.float32)  # (B, K)
    loss = reinforce_loss(log_prob, cost, cfg.baseline)
    frac = (step - 1) / max(1, cfg.steps - 1)
    for group in optimizer.param_groups:  # stateless schedule: resumes exactly
        group["lr"] = cfg.lr * (1 - (1 - cfg.lr_final_fraction) * frac)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if cfg.grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
    optimizer.step()
    return float(cost.mean()), float(loss.detach())


def validate(model, sets, router) -> dict[str, float]:
    """Mean greedy makespan of each validation set."""
    return {
        name: float(greedy_lengths(model, *data, router=router).max(1).mean())
        for name, data in sets.items()
    }


def _save_state(path: Path, cfg, model, optimizer, step, best, wall) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(
        {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "config": asdict(cfg),
            "step": step,
            "model": {
                "format": FORMAT,
                "version": FORMAT_VERSION,
                "config": asdict(model.config),
                "state_dict": model.state_dict(),
            },
            "optimizer": optimizer.state_dict(),
            "best_val": best,
            "wall_s": wall,
        },
        tmp,
    )
    tmp.replace(path)  # atomic: a kill never leaves half a checkpoint


def _load_state(path: Path, cfg: TrainConfig) -> dict:
    data = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise HaloError(f"{path} is not a halo_vrp training checkpoint")
    if data.get("version") != CHECKPOINT_VERSION:
        raise HaloError(f"{path} has training checkpoint version {data.get('version')}")
    saved = data["config"]
    if saved != asdict(cfg):
        now = asdict(cfg)
        diff = sorted(k for k in {*saved, *now} if saved.get(k) != now.get(k))
        raise HaloError(f"cannot resume {path}: its configuration differs in {diff}")
    return data


def _tensorboard(out_dir: Path, purge_step: int | None):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is an optional dependency
        return None
    return SummaryWriter(str(out_dir / "tb"), purge_step=purge_step)


def train(
    config: TrainConfig,
    out_dir: str | Path,
    resume: bool = False,
    progress: bool = False,
    stop_after: int | None = None,
    device: str | None = None,
) -> Path:
    """Train a model and return the path of its final weights (``out_dir/final.pt``).

    Inside an initialised ``torch.distributed`` process group (``halo train`` under
    ``torchrun``) every rank calls this with the same arguments; see the module docstring.

    Parameters
    ----------
    config
        The run.
    out_dir
        Where logs and checkpoints go (created).
    resume
        Continue from ``out_dir/checkpoint.pt`` (which must exist and hold the same config);
        the continued run reproduces the uninterrupted one exactly.
    progress
        Show a tqdm progress bar with the latest makespans.
    stop_after
        Stop after this step as if the run were killed there (for tests); a checkpoint is
        written at that step. The returned path then holds the weights at that step.
    device
        ``cpu`` or ``cuda`` (default: ``cuda`` when available). On ``cuda`` the network's
        forward and backward pass run on the GPU (``cuda:<local rank>`` under ``torchrun``);
        instance generation, sampling, routing and validation stay on the CPU.
    """
    cfg = config
    place = current_place(device)
    place.share(cfg.batch_size)  # fails early when the batch does not split over the ranks
    out = Path(out_dir)
    if place.is_main:
        out.mkdir(parents=True, exist_ok=True)
    ckpt_path, log_path = out / "checkpoint.pt", out / "log.csv"
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    # Tiny Adam moments and gradients become denormal floats, which made steps 7x slower.
    torch.set_flush_denormal(True)
    try:
        import numba

        numba_threads = numba.get_num_threads()
        numba.set_num_threads(min(cfg.threads, numba.config.NUMBA_NUM_THREADS))
    except ImportError:  # pragma: no cover - numba is a dependency
        numba, numba_threads = None, None

    torch.manual_seed(cfg.seed)
    net = HaloNet(cfg.model_config)
    if cfg.init and not resume:
        net.load_state_dict(_initial_weights(cfg, out, progress, place), strict=True)
    start, best, wall0 = 0, float("inf"), 0.0
    optimizer_state = None
    rows: list[dict] = []
    if resume:

        def _read() -> dict:
            if not ckpt_path.is_file():
                raise HaloError(f"nothing to resume: no {ckpt_path}")
            return _load_state(ckpt_path, cfg)

        state = place.from_main(_read)  # rank 0 reads; every rank restarts from its step
        net = model_from_checkpoint(state["model"], str(ckpt_path))
        optimizer_state = state["optimizer"]
        start, best, wall0 = state["step"], state["best_val"], state["wall_s"]
        if place.is_main and log_path.is_file():
            with log_path.open() as f:
                rows = [r for r in csv.DictReader(f) if int(r["step"]) <= start]
    model = wrap(net, place)  # on the device before the optimizer sees its parameters
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    if optimizer_state is not None:
        optimizer.load_state_dict(optimizer_state)
    if place.is_main:
        (out / "config.json").write_text(json.dumps(asdict(cfg), indent=2))
        with log_path.open("w", newline="") as f:
            writer = csv.DictWriter(f, LOG_FIELDS)
            writer.writeheader()
            writer.writerows(rows)

    router = _router()
    # numba's OpenMP layer resets the OpenMP thread count when it starts (to its own count),
    # and torch shares it: start it now, then set torch's threads (oversubscribed torch
    # threads on a busy machine made every op 100-1000x slower).
    router.route(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 1, 2)), np.ones(1, np.int64))
    torch.set_num_threads(cfg.threads)
    val_sets = _validation_sets(cfg)
    tb = _tensorboard(out, start if resume else None) if place.is_main else None
    end = cfg.steps if stop_after is None else min(cfg.steps, stop_after)
    bar = None
    if progress and place.is_main:
        from tqdm.auto import tqdm

        bar = tqdm(total=cfg.steps, initial=start, desc=f"train {cfg.model}", unit="step")
    model.train()
    t0 = time.perf_counter()
    window: list[tuple[float, float]] = []
    try:
        for step in range(start + 1, end + 1):
            window.append(train_step(model, optimizer, cfg, step, router, place))
            if bar is not None:
                bar.update(1)
            if step % cfg.val_every and step != end:
                continue
            # every rank's share of the window, averaged (equal shares: the global means)
            makespan, loss = place.mean(
                [float(np.mean([w[0] for w in window])), float(np.mean([w[1] for w in window]))]
            )
            window = []
            if not place.is_main:
                continue
            torch.set_num_threads(cfg.threads)  # in case a library reset it
            vals = validate(_on_cpu(net), val_sets, router)
            wall = wall0 + time.perf_counter() - t0
            row = {
                "step": step,
                "instances": step * cfg.batch_size,
                "train_makespan": round(makespan, 6),
                "val_centre": round(vals["val_centre"], 6),
                "val_multi": round(vals["val_multi"], 6),
                "loss": round(loss, 6),
                "wall_s": round(wall, 2),
                "instances_per_s": round(step * cfg.batch_size / max(wall, 1e-9), 2),
            }
            with log_path.open("a", newline="") as f:
                csv.DictWriter(f, LOG_FIELDS).writerow(row)
            if tb is not None:
                for key in ("train_makespan", "val_centre", "val_multi", "loss"):
                    tb.add_scalar(key, row[key], step)
            if bar is not None:
                bar.set_postfix(train=row["train_makespan"], val=row["val_centre"])
            score = (vals["val_centre"] + vals["val_multi"]) / 2
            if score < best:
                best = score
                save_model(net, out / "best.pt", asdict(cfg))
            if step % cfg.ckpt_every == 0 or step == end:
                _save_state(ckpt_path, cfg, net, optimizer, step, best, wall)
    finally:
        if bar is not None:
            bar.close()
        if tb is not None:
            tb.close()
        torch.set_num_threads(threads)
        torch.set_flush_denormal(False)
        if numba is not None:
            numba.set_num_threads(numba_threads)
    net.eval()
    final = out / "final.pt"
    if place.is_main:
        save_model(net, final, asdict(cfg))
    place.barrier()  # every rank returns once the weights are written
    return final


def _on_cpu(net: HaloNet) -> HaloNet:
    """``net`` itself on the CPU, else a CPU copy of it (validation decodes on the CPU)."""
    if next(net.parameters()).device.type == "cpu":
        return net
    return copy.deepcopy(net).cpu()


def _initial_weights(cfg: TrainConfig, out: Path, progress: bool, place: Place) -> dict:
    """The state dict of the weights ``cfg.init`` names: a recipe's ``best.pt`` (that recipe
    trained first, into ``out/<name>``, resuming it if it was cut short) or a model file.
    Rank 0 decides and reads; every rank trains the recipe together and gets the weights."""
    if cfg.init in RECIPES:
        first = out / cfg.init

        def _todo() -> tuple[bool, bool]:
            return (first / "final.pt").is_file(), (first / "checkpoint.pt").is_file()

        done, resume = place.from_main(_todo)
        if not done:
            train(RECIPES[cfg.init], first, resume=resume, progress=progress, device=place.kind)
        path = first / "best.pt"
    else:
        path = Path(cfg.init)

    def _read() -> dict:
        start = load_network(path)
        if start.config != cfg.model_config:
            raise HaloError(f"{path} is not a {cfg.model!r} network: cannot start from it")
        return start.state_dict()

    return place.from_main(_read)
