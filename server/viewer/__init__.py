"""The 3D view on a viser server: :class:`~snakecpg.server.viewer.viewer.ViserViewer` wires the shared
:mod:`~snakecpg.server.viewer.scene`, the per-browser :mod:`~snakecpg.server.viewer.panel` and each browser's
own timeline view (:mod:`~snakecpg.server.viewer.views`); :mod:`~snakecpg.server.viewer.meshes` holds the
pure geometry.
"""

from __future__ import annotations

from typing import Any


def __getattr__(name: str) -> Any:
    # ``from server.viewer import ViserViewer`` (its home before this package) without importing
    # viser for the modules that do not need it.
    if name == "ViserViewer":
        from snakecpg.server.viewer.viewer import ViserViewer

        return ViserViewer
    raise AttributeError(f"module 'server.viewer' has no attribute {name!r}")
