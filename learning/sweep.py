"""Kept for users' imports: the experiments of ``snakecpg sweep`` and ``snakecpg reproduce`` are
:mod:`snakecpg.learning.experiments.steering` and :mod:`snakecpg.learning.experiments.reproduction`; every
public name this module had is here (``steering_study`` is ``steering_experiment``, ``reproduction_study`` is
``reproduction_experiment``)."""

from snakecpg.learning.config import ConfigError, ExperimentConfig, check_friction, merge
from snakecpg.learning.experiments import reproduction, steering
from snakecpg.learning.experiments.catalog import shipped_twin
from snakecpg.learning.experiments.reproduction import (
    adaptation,
    evaluate_policy,
    format_adaptation,
    format_reproduction,
)
from snakecpg.learning.experiments.running import Tags, run_alias, save_results
from snakecpg.learning.experiments.running import run_experiment as run_study
from snakecpg.learning.experiments.running import run_summary as read_summary
from snakecpg.learning.experiments.spec import HEADING_TOLERANCE_DEG, to_toml
from snakecpg.learning.experiments.spec import Experiment as Study
from snakecpg.learning.experiments.spec import parse_experiment as parse_study
from snakecpg.learning.experiments.stats import rate_text, wilson_interval
from snakecpg.learning.experiments.steering import (
    MAX_ERROR_DEG,
    STEERING_CONDITIONS,
    SteeringCondition,
    format_steering,
    judge_steering,
    parse_condition,
    steering_config,
)
from snakecpg.learning.pool import map_jobs

steering_study = steering.steering_experiment
reproduction_study = reproduction.reproduction_experiment

__all__ = [
    "HEADING_TOLERANCE_DEG",
    "MAX_ERROR_DEG",
    "STEERING_CONDITIONS",
    "ConfigError",
    "ExperimentConfig",
    "SteeringCondition",
    "Study",
    "Tags",
    "adaptation",
    "check_friction",
    "evaluate_policy",
    "format_adaptation",
    "format_reproduction",
    "format_steering",
    "judge_steering",
    "map_jobs",
    "merge",
    "parse_condition",
    "parse_study",
    "rate_text",
    "read_summary",
    "reproduction_study",
    "run_alias",
    "run_study",
    "save_results",
    "shipped_twin",
    "steering_config",
    "steering_study",
    "to_toml",
    "wilson_interval",
]
