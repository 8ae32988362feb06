"""Measuring tools that the app never imports: ``python -m server.tools.<name>``.

* :mod:`~server.tools.bench`: what serving the dashboard costs (``--load``, ``--scrub``,
  ``--experiments``);
* :mod:`~server.tools.longrun`: a full paper run served at max speed with a viewer;
* :mod:`~server.tools.identity`: record a run, the OpenAPI schema and every command's help, and
  compare them after a change that must not change behaviour;
* :mod:`~server.tools.screenshot`: the README's picture of the dashboard;
* :mod:`~server.tools.served`, :mod:`~server.tools.viewer_probe`, :mod:`~server.tools.browser`: the
  served process and its REST client, a receive-only viser viewer, Debian chromium's path and flags
  (the tests use them too).
"""
