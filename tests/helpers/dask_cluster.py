"""A private Dask cluster for the tests: two worker processes on 127.0.0.1, OS-picked ports."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def local_cluster(n_workers: int = 2) -> Iterator[Any]:
    """A ``distributed.LocalCluster`` of single-threaded worker processes; closed on exit."""
    import distributed

    with distributed.LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address="127.0.0.1:0",  # its HTTP server: a free port, never 8787
        silence_logs=logging.ERROR,
    ) as cluster:
        yield cluster
