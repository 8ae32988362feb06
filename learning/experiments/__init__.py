"""Experiments: an experiment is a grid of training runs described by a TOML file (``snakecpg
experiment``); the shipped experiment files are package data in this folder.

* :mod:`~snakecpg.learning.experiments.spec`: the file format (:class:`Experiment`, :class:`Success`),
  reading and writing files;
* :mod:`~snakecpg.learning.experiments.catalog`: the shipped experiments, finding one by name or file;
* :mod:`~snakecpg.learning.experiments.running`: the experiment folder and :func:`run_experiment` (a local
  process pool or Ray, resumable);
* :mod:`~snakecpg.learning.experiments.stats`: success rates and intervals, :func:`experiment_report`;
* :mod:`~snakecpg.learning.experiments.figures`: :func:`write_figures`;
* :mod:`~snakecpg.learning.experiments.steering` and :mod:`~snakecpg.learning.experiments.reproduction`: the
  experiments of ``snakecpg sweep`` and ``snakecpg reproduce`` and their tables.
"""

from snakecpg.learning.experiments.catalog import find_experiment, shipped, shipped_twin
from snakecpg.learning.experiments.figures import write_figures
from snakecpg.learning.experiments.running import (
    EXPERIMENT_FILE,
    FIGURES_SUBDIR,
    RUNS_SUBDIR,
    ExperimentFolder,
    read_experiment,
    read_experiment_record,
    run_alias,
    run_experiment,
    run_summary,
)
from snakecpg.learning.experiments.spec import (
    Experiment,
    ExperimentRun,
    Success,
    load_experiment,
    parse_experiment,
    to_toml,
)
from snakecpg.learning.experiments.stats import (
    bootstrap_interval,
    experiment_report,
    format_report,
    rate_text,
    wilson_interval,
)

__all__ = [
    "EXPERIMENT_FILE",
    "FIGURES_SUBDIR",
    "RUNS_SUBDIR",
    "Experiment",
    "ExperimentFolder",
    "ExperimentRun",
    "Success",
    "bootstrap_interval",
    "experiment_report",
    "find_experiment",
    "format_report",
    "load_experiment",
    "parse_experiment",
    "rate_text",
    "read_experiment",
    "read_experiment_record",
    "run_alias",
    "run_experiment",
    "run_summary",
    "shipped",
    "shipped_twin",
    "to_toml",
    "wilson_interval",
    "write_figures",
]
