"""Run a function over many items in chunks on a Dask distributed cluster, local or remote.

One code path whatever the scheduler: the items are cut into contiguous chunks, each chunk is
one Dask task (``fn(chunk) -> list of results``, one per item, in order), and the results are
put back in item order. So the output depends only on ``fn`` and the items, never on the
scheduler, the number of workers or the chunk size.

- ``scheduler="tcp://HOST:PORT"``: an existing cluster (``dask scheduler`` plus
  ``dask worker tcp://HOST:PORT`` processes, each with quadtune installed); ``workers`` is
  not used.
- ``scheduler=None``: a private ``LocalCluster`` with ``workers`` single-threaded workers
  (default: the usable cores). More than one: worker processes on 127.0.0.1 (ports the OS
  picks; the HTTP endpoint too), for work that holds the GIL (Python-heavy ``fn``); one: a
  thread of this process over dask's in-process transport (no process start, no pickling
  across processes), for ``fn`` that parallelises itself (``sweep``'s batch engine does).

``fn`` must be importable by its module path (a module-level function, or a
``functools.partial`` of one with picklable arguments), since worker processes unpickle it by
reference. Both ``sweep`` (one in-process worker by default: its batch engine uses every core)
and ``analyze`` over many logs (worker processes: pyulog's parsing holds the GIL) run here::

    from quadtune.parallel import map_chunks

    rows = map_chunks(partial(rows_chunk, options=opts), log_paths, progress=bar)
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from quadtune.core.errors import ClusterError, ConfigError

T = TypeVar("T")
R = TypeVar("R")

CHUNKS_PER_THREAD = 4  # enough chunks for load balancing, few enough to amortise task overhead
MIN_CHUNKS = 20  # and at least this many, so progress moves in steps of 5 % or less
MAX_CHUNK = 256  # items per task at most, so progress stays fine-grained on big sweeps
CONNECT_TIMEOUT_S = 10.0
WORKER_WAIT_S = 10.0  # a scheduler with no worker yet: wait this long for one


def usable_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def chunk_size_for(n_items: int, n_threads: int) -> int:
    """Items per chunk: CHUNKS_PER_THREAD chunks per worker thread (at least MIN_CHUNKS chunks),
    1..MAX_CHUNK items each."""
    if n_items <= 0:
        return 1
    n_chunks = max(MIN_CHUNKS, CHUNKS_PER_THREAD * max(1, n_threads))
    return max(1, min(MAX_CHUNK, math.ceil(n_items / n_chunks)))


def chunks(items: Sequence[T], size: int) -> list[list[T]]:
    """Contiguous slices of ``items`` of ``size`` (the last one shorter)."""
    return [list(items[i : i + size]) for i in range(0, len(items), size)]


def check_scheduler_url(url: str) -> None:
    """``tcp://HOST:PORT`` (or ``tls://``), else a ConfigError before anything connects."""
    import re

    if not re.fullmatch(r"(tcp|tls)://[^\s/:]+:\d{1,5}", url):
        raise ConfigError(f"--scheduler {url}: expected tcp://HOST:PORT")


@contextlib.contextmanager
def dask_client(
    scheduler: str | None = None,
    workers: int | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    preload: Sequence[str] = (),
) -> Iterator[Any]:
    """A ``distributed.Client`` on ``scheduler``, or on a private local cluster; closed on exit.

    ``preload``: modules the local workers' fork server imports once, besides distributed and
    the scientific stack, so that no worker imports them again (only before the fork server's
    first start in this process)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        check_scheduler_url(scheduler)
        try:
            client = Client(scheduler, timeout=connect_timeout_s, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            yield client
        return
    n = workers if workers is not None else usable_cores()
    if n < 1:
        raise ClusterError(f"--workers {n}: expected at least 1")
    # one worker: in this process over dask's in-process transport (no sockets); more: TCP on
    # the loopback with ports the OS picks
    where = {"host": "127.0.0.1", "scheduler_port": 0} if n > 1 else {}
    import dask

    # the workers' statistical profiler samples every thread's stack every 10 ms: on
    # Python-heavy tasks (pyulog, pandas) it cost about 15 % more CPU (40 logs of analyze)
    # forkserver, not fork: this process runs threads (the cluster's own event loop among
    # them), and a worker forked while one of them held a lock waits on it for ever (seen
    # once under load: a worker of analyze --jobs 2 stuck in a futex after the fork). The
    # fork server is a fresh single-threaded process that imports distributed and its
    # packages (numpy, pandas, ...) once and forks the workers from there.
    settings = {
        "distributed.worker.profile.enabled": False,
        "distributed.worker.multiprocessing-method": "forkserver",
    }
    with dask.config.set(settings):
        if n > 1:
            _preload_fork_server(preload)
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=n > 1,
            dashboard_address="127.0.0.1:0",  # its HTTP server: a free port, never 8787
            silence_logs=logging.ERROR,
            **where,
        )
    with cluster, Client(cluster, set_as_default=False) as client:
        yield client


#: What the fork server imports before it forks workers (with the task's own module).
FORK_SERVER_PRELOAD = ("distributed", "numpy", "scipy", "pandas", "pyulog")


def _preload_fork_server(modules: Sequence[str]) -> None:
    """Have the fork server import :data:`FORK_SERVER_PRELOAD` and ``modules``: after
    distributed's own first call (which sets its list), before the server starts."""
    from distributed.utils import get_mp_context

    get_mp_context().set_forkserver_preload([*FORK_SERVER_PRELOAD, *modules])


def cluster_threads(client: Any, wait_s: float | None = None) -> int:
    """Worker threads the cluster has (waiting up to ``wait_s`` for a first worker)."""
    wait_s = WORKER_WAIT_S if wait_s is None else wait_s
    if not client.nthreads():
        try:
            client.wait_for_workers(1, timeout=wait_s)
        except TimeoutError:
            where = client.scheduler.address
            raise ClusterError(f"scheduler {where}: no workers connected in {wait_s:g} s") from None
    return int(sum(client.nthreads().values()))


def map_chunks(
    fn: Callable[[list[T]], list[R]],
    items: Sequence[T],
    *,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[R]:
    """``fn`` over ``items`` in chunks on Dask; results in item order.

    ``client``: an open ``distributed.Client`` to reuse; else one is opened on ``scheduler``
    (or a local cluster of ``workers`` processes) for this call. ``chunk_size``: items per task
    (default :func:`chunk_size_for`). ``progress(done, total)`` is called as chunks finish.
    An exception raised by ``fn`` is re-raised here, after the remaining tasks are cancelled.
    """
    if not items:
        return []
    if client is None:
        task_module = getattr(getattr(fn, "func", fn), "__module__", None)
        preload = (task_module,) if task_module else ()
        with dask_client(scheduler, workers, preload=preload) as own:
            return map_chunks(fn, items, client=own, chunk_size=chunk_size, progress=progress)
    size = chunk_size or chunk_size_for(len(items), cluster_threads(client))
    return _run(client, fn, chunks(items, size), len(items), progress)


def _run(
    client: Any,
    fn: Callable[[list[T]], list[R]],
    parts: list[list[T]],
    total: int,
    progress: Callable[[int, int], None] | None,
) -> list[R]:
    from distributed import as_completed

    futures = [client.submit(fn, part, pure=False) for part in parts]
    index = {f.key: i for i, f in enumerate(futures)}
    out: list[list[R] | None] = [None] * len(parts)
    done = 0
    if progress is not None:
        progress(0, total)
    try:
        for fut in as_completed(futures, loop=client.loop):
            res = fut.result()
            i = index[fut.key]
            if len(res) != len(parts[i]):
                name = getattr(fn, "__name__", type(fn).__name__)  # a partial has none
                raise ValueError(f"{name}: {len(res)} results for {len(parts[i])} items")
            out[i] = res
            done += len(res)
            if progress is not None:
                progress(done, total)
    except BaseException as exc:  # asyncio's CancelledError is not an Exception
        if _lost(exc):
            raise ClusterError(f"cluster lost the work: {type(exc).__name__}: {exc}") from None
        raise
    finally:
        client.cancel(futures)
    return [r for part in out for r in (part or [])]


def _lost(exc: BaseException) -> bool:
    """Whether an exception is the cluster's (workers killed, scheduler gone), not ``fn``'s."""
    import asyncio
    import concurrent.futures

    cancelled = (asyncio.CancelledError, concurrent.futures.CancelledError)
    return isinstance(exc, cancelled) or type(exc).__module__.startswith("distributed")
