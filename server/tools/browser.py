"""Debian's chromium for the page tests, the benches and the screenshot: its path and flags, and the
processes it runs (found and pinned to cores with psutil).

Never a downloaded browser build: Playwright drives ``/usr/bin/chromium`` (``apt-get install
chromium``). The flags keep a headless Chromium off this machine's closed network.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable

import psutil

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]


def require_chromium() -> None:
    """RuntimeError saying how to install it when Debian's chromium is missing."""
    if not os.path.exists(CHROMIUM):
        raise RuntimeError(f"{CHROMIUM} is missing: apt-get install -y chromium")


def chromium_pids() -> list[int]:
    """The Chromium processes running now (other than this one)."""
    me = os.getpid()
    out = []
    for proc in psutil.process_iter(["pid", "cmdline"]):
        cmdline = proc.info.get("cmdline") or []
        if proc.info["pid"] != me and any("chromium" in part for part in cmdline):
            out.append(proc.info["pid"])
    return out


def pin(pids: Iterable[int], cpus: set[int]) -> None:
    """Put every thread of the processes ``pids`` on ``cpus`` (Linux; threads they start later inherit
    it). Processes that are gone are skipped."""
    for pid in pids:
        try:
            threads = psutil.Process(pid).threads()
        except psutil.Error:
            continue
        for thread in threads:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(thread.id, cpus)
