"""The old module paths of ``server`` (before it was split into packages by job), still importable.

``import server.worker`` gives a module holding the public names of :mod:`server.live.worker`, and
``python -m server.bench`` runs :mod:`server.tools.bench`: users' scripts and the commands in older
notes keep working. :data:`MOVED` is the whole table; :func:`install` (called by ``server/__init__``)
puts the finder on ``sys.meta_path``. New code imports the new paths.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from types import CodeType, ModuleType

MOVED: dict[str, tuple[str, ...]] = {
    "server.worker": ("server.live.worker",),
    "server.commands": ("server.live.commands",),
    "server.pacing": ("server.live.pacing",),
    "server.history": ("server.live.history",),
    "server.status": ("server.live.status",),
    "server.publisher": ("server.live.publisher",),
    "server.frames": ("server.live.frames",),
    "server.scene": ("server.viewer.scene",),
    "server.panel": ("server.viewer.panel",),
    "server.meshes": ("server.viewer.meshes",),
    "server.runs": ("server.store.runs",),
    "server.experiments": ("server.store.experiments",),
    "server.timeline": ("server.store.poses", "server.viewer.views"),
    "server.served": ("server.tools.served",),
    "server.viewer_probe": ("server.tools.viewer_probe",),
    "server.bench": ("server.tools.bench",),
    "server.longrun": ("server.tools.longrun",),
}
"""Old module -> the module(s) its public names now live in (``server.timeline`` was split in two)."""


class _MovedFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the old names of :data:`MOVED`; the module it makes holds its new homes' public names."""

    def find_spec(self, fullname: str, path=None, target=None):  # noqa: ANN001 - importlib's protocol
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec) -> None:  # noqa: ANN001
        return None  # the default module object

    def exec_module(self, module: ModuleType) -> None:
        homes = MOVED[module.__name__]
        module.__doc__ = f"Moved: {module.__name__} is now {' and '.join(homes)} (this name is kept)."
        for home in homes:
            new = importlib.import_module(home)
            public = getattr(new, "__all__", None) or [n for n in vars(new) if not n.startswith("_")]
            for name in public:
                setattr(module, name, getattr(new, name))

    def get_code(self, fullname: str) -> CodeType | None:
        """The code of the new module, so ``python -m <old name>`` runs it as ``__main__``."""
        spec = importlib.util.find_spec(MOVED[fullname][0])
        return spec.loader.get_code(spec.name) if spec is not None and spec.loader is not None else None


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
