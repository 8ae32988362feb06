"""The live run: the training worker thread and what it shares with the web side.

:mod:`~server.live.worker` owns the Trainer (and so MuJoCo); the REST handlers talk to it only
through typed :mod:`~server.live.commands`; :mod:`~server.live.pacing` keeps sim time on the wall
clock; :mod:`~server.live.history` bounds the curves and the trail; :mod:`~server.live.status` is
what the worker reports; :mod:`~server.live.publisher` and :mod:`~server.live.frames` are what it
sends to the 3D view.
"""
