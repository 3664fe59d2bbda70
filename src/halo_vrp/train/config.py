"""What defines a training run, and the named recipes of the shipped weights."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from halo_vrp.allocator.model import ModelConfig
from halo_vrp.errors import HaloError
from halo_vrp.train.curriculum import Curriculum, check_fleet_sizes
from halo_vrp.train.reinforce import BASELINES

INSTANCES = ("offline", "local-views")


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (all plain values, so ``TrainConfig(**kw)``).

    The shipped weights each come from a named recipe, ``named`` (``halo train --config
    NAME``); its defaults are the recipe.

    Parameters
    ----------
    model
        Named architecture (``halo_vrp.allocator.model.ModelConfig.named``).
    seed
        Seeds the initial weights, the instances and the samples.
    steps
        Optimizer steps.
    batch_size, samples
        Instances per step and sampled allocations per instance (``B x K`` routed per step).
    num_tasks, num_robots
        Training instance size (the paper: 100 and 10).
    lr, lr_final_fraction, grad_clip
        Adam learning rate; the rate at the last step as a fraction of ``lr``, reached by a
        linear decay (1: constant); gradient-norm clipping (0: none).
    baseline
        REINFORCE baseline, ``instance`` or ``batch`` (``halo_vrp.train.reinforce``).
    single_random
        ``Curriculum.single_random``: share of the single-depot instances whose depot
        spreads over the square with the curriculum instead of staying at the centre (0: none).
    instances
        ``"offline"``: the depot curriculum's instances; ``"local-views"``: the online planner's
        local views of ``halo_vrp.train.views`` (robots away from their depots; the
        curriculum and ``num_tasks`` / ``num_robots`` then apply to validation only, and the
        ``val_multi`` set holds fixed local views of 4 robots and 20 tasks).
    robots_choices
        ``Curriculum.fleet_sizes``: each step draws its fleet size from these (empty: every
        step has ``num_robots``). The validation sets keep ``num_robots``.
    init
        Start from trained weights instead of random ones: the name of a recipe (trained
        first, into ``OUT/<name>/``, and its ``best.pt`` taken) or a model file.
    val_size, val_every, ckpt_every
        Validation instances per set (centre depot and one depot per robot, fixed seeds),
        validation/log period and checkpoint period (a multiple of ``val_every``).
    threads
        Torch and numba threads used by the run.
    """

    model: str = "default"
    seed: int = 0
    steps: int = 20000
    batch_size: int = 16
    samples: int = 8
    num_tasks: int = 100
    num_robots: int = 10
    lr: float = 1e-3
    lr_final_fraction: float = 1.0
    grad_clip: float = 1.0
    baseline: str = "instance"
    single_random: float = 0.0
    instances: str = "offline"
    robots_choices: tuple[int, ...] = ()
    init: str = ""
    val_size: int = 64
    val_every: int = 100
    ckpt_every: int = 500
    threads: int = 1

    def __post_init__(self) -> None:
        _ = self.model_config  # validates the name
        object.__setattr__(self, "robots_choices", check_fleet_sizes(self.robots_choices))
        for name in ("steps", "batch_size", "samples", "num_tasks", "num_robots", "val_size"):
            if getattr(self, name) < 1:
                raise HaloError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.val_every < 1 or self.ckpt_every < 1 or self.ckpt_every % self.val_every:
            raise HaloError("ckpt_every must be a positive multiple of val_every")
        if self.baseline not in BASELINES:
            raise HaloError(f"unknown baseline {self.baseline!r}; choose from {BASELINES}")
        if self.baseline == "instance" and self.samples < 2:
            raise HaloError("the instance baseline needs samples >= 2")
        if not 0 < self.lr_final_fraction <= 1:
            raise HaloError("lr_final_fraction must lie in (0, 1]")
        if self.lr <= 0 or self.grad_clip < 0 or self.threads < 1:
            raise HaloError("lr must be positive; grad_clip >= 0; threads >= 1")
        _ = self.schedule  # validates single_random
        if self.instances not in INSTANCES:
            raise HaloError(f"instances must be one of {INSTANCES}, got {self.instances!r}")

    @classmethod
    def named(cls, name: str, **overrides) -> TrainConfig:
        """The recipe ``name`` of ``RECIPES`` (the shipped weights' own), with overrides."""
        if name not in RECIPES:
            raise HaloError(f"unknown training recipe {name!r}; choose from {', '.join(RECIPES)}")
        return replace(RECIPES[name], **overrides)

    @classmethod
    def quick(cls, name: str = "default", **overrides) -> TrainConfig:
        """Recipe ``name`` cut to a run of a few seconds, for CI and smoke tests."""
        base = dict(
            steps=20,
            batch_size=4,
            samples=4,
            num_tasks=20,
            num_robots=3,
            robots_choices=(),
            init="",
            val_size=8,
            val_every=5,
            ckpt_every=10,
        )
        return cls.named(name, **{**base, **overrides})

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        extra = set(data) - known
        if extra:
            raise HaloError(f"unknown training configuration keys {sorted(extra)}")
        return cls(**data)

    @property
    def model_config(self) -> ModelConfig:
        return ModelConfig.named(self.model)

    @property
    def schedule(self) -> Curriculum:
        return Curriculum(
            ramp_steps=max(1, self.steps // 2),
            single_random=self.single_random,
            fleet_sizes=self.robots_choices,
        )


# The recipes of the shipped weights (halo_vrp/allocator/weights/NAME.pt is OUT/best.pt of
# ``halo train --config NAME --output-dir OUT``).
RECIPES = {
    # 28,000 steps of 16 instances x 8 samples, fleets of 5 and 10, half the single depots
    # anywhere in the square: 76 minutes on one core of the project's 2-core machine
    "default": TrainConfig(
        model="default",
        steps=28000,
        lr=1e-3,
        lr_final_fraction=0.1,
        robots_choices=(5, 10),
        single_random=0.5,
    ),
    # the paper's training: batch-mean baseline over 512 routed allocations per step
    # (64 instances x 8 samples), Adam at a constant lr of 1e-4
    "paper": TrainConfig(
        model="paper", steps=1500, batch_size=64, baseline="batch", lr=1e-4, threads=2
    ),
    # the online weights: the default architecture with equal-count anchors trained offline
    # ("online-base"), then fine-tuned on the online planner's local views
    "online-base": TrainConfig(model="online", steps=14000, lr=1e-3, lr_final_fraction=0.1),
    "online": TrainConfig(
        model="online",
        instances="local-views",
        steps=12000,
        lr=3e-4,
        lr_final_fraction=0.1,
        init="online-base",
    ),
}
