"""The outermost layer: the live dashboard (FastAPI + viser) and the ``snakecpg`` command.

Imports :mod:`learning` and :mod:`sim`; nothing imports it. One package per job:

* :mod:`server.app`: builds the FastAPI app (``create_app``) and serves it (``serve``);
  :mod:`server.security` guards Host, Origin and body size;
* :mod:`server.api`: the REST API, one router and its models per file;
* :mod:`server.live`: the training thread (the one owner of MuJoCo), its commands, pacing, history
  and status;
* :mod:`server.viewer`: the viser 3D view (scene, panel, meshes, per-browser views);
* :mod:`server.store`: run and experiment folders as the server reads them (listing, downloads,
  pose logs, comparing curves);
* :mod:`server.cli`: the ``snakecpg`` command;
* :mod:`server.tools`: measuring tools the app never imports (benches, the long run, the served
  process, the byte-identity check, the screenshot).

The old flat module names (``server.worker``, ``server.bench``, ...) still import: :mod:`server._moved`.
"""

from server import _moved

_moved.install()
