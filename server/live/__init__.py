"""The live run: the training worker thread and what it shares with the web side.

:mod:`~snakecpg.server.live.worker` owns the Trainer (and so MuJoCo); the REST handlers talk to it only
through typed :mod:`~snakecpg.server.live.commands`; :mod:`~snakecpg.server.live.pacing` keeps sim time on
the wall clock; :mod:`~snakecpg.server.live.history` bounds the curves and the trail;
:mod:`~snakecpg.server.live.status` is what the worker reports; :mod:`~snakecpg.server.live.publisher` and
:mod:`~snakecpg.server.live.frames` are what it sends to the 3D view.
"""
