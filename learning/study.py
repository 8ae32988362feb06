"""Kept for users' imports: experiments (grids of runs from TOML files) are the package
:mod:`snakecpg.learning.experiments`; every public name this module had is here, as an alias of its new
home (the renamed ones below, old name = new name)."""

from collections.abc import Callable, Iterator
from typing import Any

from snakecpg.learning.experiments import catalog, running, spec, stats
from snakecpg.learning.experiments.catalog import shipped, shipped_dir, shipped_twin
from snakecpg.learning.experiments.figures import write_figures
from snakecpg.learning.experiments.running import EXPERIMENT_FILE, FIGURES_SUBDIR, RUNS_SUBDIR
from snakecpg.learning.experiments.spec import (
    NAME_RE,
    SUCCESS_KEYS,
    Success,
    flatten,
    run_id_of,
    to_toml,
)
from snakecpg.learning.experiments.stats import (
    BOOTSTRAP_SAMPLES,
    bootstrap_interval,
    format_report,
    rate_text,
    wilson_interval,
)
from snakecpg.learning.pool import map_jobs_unordered
from snakecpg.learning.run_folder import PLOT_FILES, run_state

Study = spec.Experiment
StudyRun = spec.ExperimentRun
STUDY_KEYS = spec.EXPERIMENT_KEYS
parse_study = spec.parse_experiment
load_study = spec.load_experiment
find_study = catalog.find_experiment
StudyFolder = running.ExperimentFolder
run_study = running.run_experiment
read_summary = running.run_summary
_run_one = running.train_one
study_report = stats.experiment_report


def local_engine(jobs: int) -> Callable[[Callable, list], Iterator[dict[str, Any]]]:
    """Runs tasks in ``jobs`` processes, results as they finish
    (:func:`snakecpg.learning.pool.map_jobs_unordered`)."""
    return lambda fn, tasks: map_jobs_unordered(fn, tasks, jobs)


__all__ = [
    "BOOTSTRAP_SAMPLES",
    "EXPERIMENT_FILE",
    "FIGURES_SUBDIR",
    "NAME_RE",
    "PLOT_FILES",
    "RUNS_SUBDIR",
    "STUDY_KEYS",
    "SUCCESS_KEYS",
    "Study",
    "StudyFolder",
    "StudyRun",
    "Success",
    "bootstrap_interval",
    "find_study",
    "flatten",
    "format_report",
    "load_study",
    "local_engine",
    "parse_study",
    "rate_text",
    "read_summary",
    "run_id_of",
    "run_state",
    "run_study",
    "shipped",
    "shipped_dir",
    "shipped_twin",
    "study_report",
    "to_toml",
    "wilson_interval",
    "write_figures",
]
