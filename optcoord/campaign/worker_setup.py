"""Set-up of each worker process of the campaign's local cluster (a Dask preload).

A terminal's Ctrl-C signals the whole foreground process group: every worker would print its
own ``KeyboardInterrupt`` traceback.  The campaign's own process is the one that stops the
campaign (it keeps the finished rows and shuts the cluster down), so a worker ignores SIGINT;
SIGTERM, which the cluster uses to stop a worker, keeps its default.
"""

from __future__ import annotations

import signal
from typing import Any

__all__ = ["dask_setup"]


def dask_setup(worker: Any) -> None:
    """Called by Dask in each worker process as it starts (also when a worker is restarted)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
