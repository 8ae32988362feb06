"""Measuring tools that the app never imports: ``python -m snakecpg.server.tools.<name>``.

* :mod:`~snakecpg.server.tools.bench`: what serving the dashboard costs (``--load``, ``--scrub``,
  ``--experiments``);
* :mod:`~snakecpg.server.tools.longrun`: a full paper run served at max speed with a viewer;
* :mod:`~snakecpg.server.tools.identity`: record a run, the OpenAPI schema and every command's help, and
  compare them after a change that must not change behaviour;
* :mod:`~snakecpg.server.tools.screenshot`: the README's picture of the dashboard;
* :mod:`~snakecpg.server.tools.served`, :mod:`~snakecpg.server.tools.viewer_probe`,
  :mod:`~snakecpg.server.tools.browser`: the
  served process and its REST client, a receive-only viser viewer, Debian chromium's path and flags
  (the tests use them too).
"""
