"""Run and experiment folders as the server reads them: the runs table and downloads
(:mod:`~server.store.runs`), experiment folders, their processes and the compare view
(:mod:`~server.store.experiments`), and any run's pose log read back as poses
(:mod:`~server.store.poses`). The folders' file names belong to :mod:`learning.run_folder`.
"""
