"""Kept for users' imports: the experiments of ``snakecpg sweep`` and ``snakecpg reproduce`` are
:mod:`learning.experiments.steering` and :mod:`learning.experiments.reproduction`; every public name
this module had is here (``steering_study`` is ``steering_experiment``, ``reproduction_study`` is
``reproduction_experiment``)."""

from learning.config import ConfigError, ExperimentConfig, check_friction, merge
from learning.experiments import reproduction, steering
from learning.experiments.catalog import shipped_twin
from learning.experiments.reproduction import (
    adaptation,
    evaluate_policy,
    format_adaptation,
    format_reproduction,
)
from learning.experiments.running import Tags, run_alias, save_results
from learning.experiments.running import run_experiment as run_study
from learning.experiments.running import run_summary as read_summary
from learning.experiments.spec import HEADING_TOLERANCE_DEG, to_toml
from learning.experiments.spec import Experiment as Study
from learning.experiments.spec import parse_experiment as parse_study
from learning.experiments.stats import rate_text, wilson_interval
from learning.experiments.steering import (
    MAX_ERROR_DEG,
    STEERING_CONDITIONS,
    SteeringCondition,
    format_steering,
    judge_steering,
    parse_condition,
    steering_config,
)
from learning.pool import map_jobs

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
