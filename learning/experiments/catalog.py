"""The shipped experiments (the ``*.toml`` files beside this module, package data), finding an
experiment by name or by file, and the experiment of a command's flags (``snakecpg sweep``,
``reproduce``), which is a shipped one when it runs exactly the same runs."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from snakecpg.learning.config.run import ConfigError
from snakecpg.learning.experiments.spec import Experiment, load_experiment, parse_experiment, to_toml


def shipped_dir() -> Path:
    """The folder of the shipped experiment files (package data beside this module)."""
    return Path(str(resources.files("snakecpg.learning.experiments")))


def shipped() -> dict[str, Path]:
    """The project's own experiment files (package data), by name."""
    out = {}
    for path in sorted(shipped_dir().glob("*.toml")):
        out[load_experiment(path).name] = path
    return out


def find_experiment(name_or_path: str) -> Experiment:
    """A shipped experiment by name, or an experiment file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return load_experiment(path)
    files = shipped()
    if name_or_path not in files:
        raise ConfigError(
            f"no shipped experiment {name_or_path!r}; choose from {', '.join(files)} or give a file"
        )
    return load_experiment(files[name_or_path])


def shipped_twin(experiment: Experiment) -> Experiment | None:
    """The shipped experiment that runs exactly ``experiment``'s runs (same run ids, same configs),
    if one does: ``snakecpg sweep --seeds 5`` is ``sweep-45``, and its folder is the same one."""
    ids = [r.run_id for r in experiment.runs()]
    digest = None
    for path in shipped().values():
        other = load_experiment(path)
        if [r.run_id for r in other.runs()] != ids:  # cheap: a twin has the same run ids
            continue
        digest = digest or experiment.digest()
        if other.digest() == digest:
            return other
    return None


def named_experiment(doc: dict[str, Any], stem: str) -> Experiment:
    """The experiment of a command's flags (``doc``): the shipped experiment if one runs exactly
    these runs, else ``doc`` named ``<stem>-<digest>`` (different flags, different folders)."""
    experiment = parse_experiment(doc)
    twin = shipped_twin(experiment)
    if twin is not None:
        return twin
    named = {**doc, "name": f"{stem}-{experiment.digest()[:8]}"}
    return parse_experiment(named, to_toml(named))
