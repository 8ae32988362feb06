"""The old module paths of the server package (before it was split into packages by job), still
importable.

``import snakecpg.server.worker`` gives a module holding the public names of
:mod:`snakecpg.server.live.worker`, and ``python -m snakecpg.server.bench`` runs
:mod:`snakecpg.server.tools.bench`: users' scripts and the commands in older notes keep working. In a
source checkout the pre-``snakecpg`` spellings (``python -m server.bench`` run from the checkout's root)
work too, since the finder serves whichever name the server package was imported under.
:data:`MOVED` is the whole table; :func:`install` (called by the package's ``__init__``) puts the
finder on ``sys.meta_path``. New code imports the new paths.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from types import CodeType, ModuleType

MOVED: dict[str, tuple[str, ...]] = {
    "worker": ("live.worker",),
    "commands": ("live.commands",),
    "pacing": ("live.pacing",),
    "history": ("live.history",),
    "status": ("live.status",),
    "publisher": ("live.publisher",),
    "frames": ("live.frames",),
    "scene": ("viewer.scene",),
    "panel": ("viewer.panel",),
    "meshes": ("viewer.meshes",),
    "runs": ("store.runs",),
    "experiments": ("store.experiments",),
    "timeline": ("store.poses", "viewer.views"),
    "served": ("tools.served",),
    "viewer_probe": ("tools.viewer_probe",),
    "bench": ("tools.bench",),
    "longrun": ("tools.longrun",),
}
"""Old module -> the module(s) its public names now live in, both relative to the server package
(``timeline`` was split in two)."""


def moved(package: str = "snakecpg.server") -> dict[str, tuple[str, ...]]:
    """:data:`MOVED` with full names: old module -> its new homes, under ``package``."""
    return {f"{package}.{old}": tuple(f"{package}.{home}" for home in homes) for old, homes in MOVED.items()}


class _MovedFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the old names of :data:`MOVED` under each server package it was installed for; the module
    it makes holds its new homes' public names."""

    def __init__(self) -> None:
        self.names: dict[str, tuple[str, ...]] = {}

    def find_spec(self, fullname: str, path=None, target=None):  # noqa: ANN001 - importlib's protocol
        if fullname not in self.names:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec) -> None:  # noqa: ANN001
        return None  # the default module object

    def exec_module(self, module: ModuleType) -> None:
        homes = self.names[module.__name__]
        module.__doc__ = f"Moved: {module.__name__} is now {' and '.join(homes)} (this name is kept)."
        for home in homes:
            new = importlib.import_module(home)
            public = getattr(new, "__all__", None) or [n for n in vars(new) if not n.startswith("_")]
            for name in public:
                setattr(module, name, getattr(new, name))

    def get_code(self, fullname: str) -> CodeType | None:
        """The code of the new module, so ``python -m <old name>`` runs it as ``__main__``."""
        spec = importlib.util.find_spec(self.names[fullname][0])
        return spec.loader.get_code(spec.name) if spec is not None and spec.loader is not None else None


def install(package: str = "snakecpg.server") -> None:
    """Put the finder on ``sys.meta_path`` (once) and serve the old names under ``package``."""
    finder = next((f for f in sys.meta_path if isinstance(f, _MovedFinder)), None)
    if finder is None:
        finder = _MovedFinder()
        sys.meta_path.append(finder)
    finder.names.update(moved(package))
