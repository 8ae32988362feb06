"""Kept for users' imports: the single training run's module is :mod:`snakecpg.learning.training`, and
``run_experiment`` is :func:`snakecpg.learning.training.train` (an *experiment* is now a grid of runs,
:mod:`snakecpg.learning.experiments`)."""

from snakecpg.learning.run_folder import METRIC_COLUMNS
from snakecpg.learning.training import BodyPose, StepRecord, Trainer, train

run_experiment = train

__all__ = ["METRIC_COLUMNS", "BodyPose", "StepRecord", "Trainer", "run_experiment", "train"]
