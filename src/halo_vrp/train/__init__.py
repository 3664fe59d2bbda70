"""Training the HALO allocator: REINFORCE with swappable baselines, the curriculum, the loop."""

from halo_vrp.train.config import RECIPES, TrainConfig
from halo_vrp.train.curriculum import Curriculum, sample_batch
from halo_vrp.train.reinforce import BASELINES, advantages, reinforce_loss
from halo_vrp.train.trainer import train

__all__ = [
    "BASELINES",
    "Curriculum",
    "RECIPES",
    "TrainConfig",
    "advantages",
    "reinforce_loss",
    "sample_batch",
    "train",
]
