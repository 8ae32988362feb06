"""snakecpg: a live, browser-watchable reproduction of CPG-actor-critic learning for a wheeled snake
robot (MuJoCo + Ekeberg's lamprey CPG).

The project's one import name. Its subpackages are the repository's top-level folders:

* :mod:`snakecpg.sim`: the plant (MuJoCo snake, CPG, the floor under the wheels);
* :mod:`snakecpg.learning`: the learner, training runs, run folders, experiments, the notebook API
  (:mod:`snakecpg.learning.notebook`);
* :mod:`snakecpg.server`: the dashboard (FastAPI + viser) and the ``snakecpg`` command;
* :mod:`snakecpg.web`: the dashboard page (package data).

Installed (a wheel or ``pip install -e .``) only ``snakecpg`` is claimed; setuptools maps
``snakecpg.sim`` to ``sim/`` and so on (pyproject.toml ``[tool.setuptools] package-dir``). In a source
checkout used without installing (``PYTHONPATH=<checkout>``), this file adds the checkout's root to
the package's path, so the same names resolve to that checkout's folders.
"""

from __future__ import annotations

import sys
from pathlib import Path

__version__ = "0.1.0"
ENV_ID = "snakecpg/CPGSnake-v0"
"""The Gymnasium environment's id (:class:`snakecpg.learning.env.CPGSnakeEnv`)."""

_CHECKOUT = Path(__file__).resolve().parent.parent
if (_CHECKOUT / "pyproject.toml").is_file() and (_CHECKOUT / "sim" / "__init__.py").is_file():
    # A source checkout: snakecpg.sim is <checkout>/sim (an installed wheel has snakecpg/sim itself).
    __path__.append(str(_CHECKOUT))  # noqa: F821 - the package's own __path__


def register_env() -> None:
    """Register :data:`ENV_ID` with gymnasium (once), without importing the environment's module."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="snakecpg.learning.env:CPGSnakeEnv")


if "gymnasium" in sys.modules:  # gymnasium first, then snakecpg: gymnasium.make(ENV_ID) works
    register_env()
