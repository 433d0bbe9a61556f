"""Where chunks of work run: in this process, on a Dask ``LocalCluster``, or on an existing
Dask cluster. Used by :mod:`armfuzzy.studies.sweep` and by PSO's swarm evaluation.

An executor maps a top-level (picklable) function over work items and yields ``(i, value)``
as each item finishes, in completion order; ``value`` is the exception when the item raised
(or, on Dask, when its worker died more often than the scheduler allows), so a caller can record
the failure and go on. Dask reschedules the tasks of a worker that dies on the others by itself.
Large arguments shared by every item (a robot model) are given once, as ``shared``: Dask scatters
them to the workers once instead of pickling them into every task.

dask is optional (``pip install "armfuzzy[dask]"``); it is imported only when an executor that
needs it is built.
"""

from __future__ import annotations

import itertools
import logging
import os
import re
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

from ..core.errors import InputError

DASK_HINT = 'pip install "armfuzzy[dask]"'
#: Seconds to wait for an existing scheduler to answer (``--scheduler``).
CONNECT_TIMEOUT = 10.0
#: Seconds to wait for an existing scheduler to have at least one worker.
WORKER_TIMEOUT = 60.0

#: Worker processes of a LocalCluster per CPU, at most: the work is CPU-bound, so more only
#: costs memory and start-up (and, in the thousands, exhausts the system's semaphores).
WORKERS_PER_CPU = 4

# tcp://HOST:PORT, HOST a name, an IPv4 address or a bracketed IPv6 address.
_ADDRESS = re.compile(r"^tcp://(\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+):[0-9]{1,5}$")
#: Address schemes Dask knows (distributed.comm), and why armfuzzy takes only tcp.
_OTHER_SCHEMES = {
    "tls": "needs TLS certificates, which armfuzzy does not pass",
    "wss": "needs TLS certificates, which armfuzzy does not pass",
    "ws": "needs the websocket extra of distributed",
    "ucx": "needs ucx-py",
    "inproc": "is within one process only",
}


def _main_thread() -> bool:
    # signal.signal works in the main thread only (a caller may run studies in a thread).
    return threading.current_thread() is threading.main_thread()


def max_workers() -> int:
    """The most worker processes :func:`make_executor` starts here: :data:`WORKERS_PER_CPU` x
    the CPUs this process may use."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return WORKERS_PER_CPU * max(1, cpus)


def check_scheduler_address(address: object) -> str:
    """``address`` if it is ``tcp://HOST:PORT``, else an InputError saying what to give."""
    if not isinstance(address, str):
        raise InputError(f"scheduler address must be a string tcp://HOST:PORT, got {address!r}")
    if _ADDRESS.match(address):
        port = int(address.rsplit(":", 1)[1])
        if 1 <= port <= 65535:
            return address
        raise InputError(f"scheduler address {address}: port {port} is not in 1..65535")
    scheme = address.split("://", 1)[0].lower() if "://" in address else None
    if scheme in _OTHER_SCHEMES:
        raise InputError(
            f"scheduler address {address}: {scheme}:// {_OTHER_SCHEMES[scheme]}; give "
            "tcp://HOST:PORT (for TLS, connect a distributed.Client yourself and pass "
            "DaskExecutor(client) to the library)"
        )
    if scheme is not None and scheme != "tcp":
        raise InputError(
            f"scheduler address {address}: unknown scheme {scheme}:// (Dask's are tcp, tls, ws, "
            "wss, ucx, inproc); give tcp://HOST:PORT, as 'dask scheduler' prints it"
        )
    raise InputError(
        f"scheduler address must look like tcp://HOST:PORT (as 'dask scheduler' prints it), "
        f"got {address!r}"
    )


def require_dask(what: str) -> Any:
    """``dask.distributed``, or an :class:`InputError` that names the pip command."""
    try:
        import dask.distributed as dd
    except ImportError as exc:
        raise InputError(
            f"{what} needs dask.distributed, which is not installed ({exc}); install it with: "
            f"{DASK_HINT}"
        ) from None
    return dd


class InProcessExecutor:
    """Runs every item here, one after the other (no cluster needed)."""

    name = "in-process"
    n_workers = 1

    def map_unordered(
        self,
        fn: Callable[..., Any],
        items: Iterable[Any],
        shared: Mapping[str, Any] | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(i, fn(item, **shared))``, or ``(i, exception)`` when the item raised."""
        extra = dict(shared or {})
        for i, item in enumerate(items):
            try:
                value = fn(item, **extra)
            except Exception as exc:  # recorded by the caller, never dropped
                value = exc
            yield i, value

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> InProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class DaskExecutor:
    """Runs items as tasks on a ``dask.distributed`` client.

    Parameters
    ----------
    client : distributed.Client
        The client; it is closed by :meth:`close` only if ``owns`` is true.
    cluster : distributed.LocalCluster, optional
        A cluster started for this executor, closed with it.
    owns : bool
        Close ``client`` (and ``cluster``) on :meth:`close`.
    """

    def __init__(self, client: Any, cluster: Any = None, owns: bool = True):
        self.client = client
        self.cluster = cluster
        self.owns = owns
        self.name = f"dask {client.scheduler.address}" if client.scheduler else "dask"

    @property
    def n_workers(self) -> int:
        """Worker threads in the cluster now (at least 1)."""
        return max(1, sum(self.client.nthreads().values()))

    def map_unordered(
        self,
        fn: Callable[..., Any],
        items: Iterable[Any],
        shared: Mapping[str, Any] | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(i, fn(item, **shared))`` as tasks finish, or ``(i, exception)``.

        At most a few tasks per worker thread are in flight, so a study of 10^6 runs neither
        holds 10^4 futures nor their results in memory.
        """
        dd = require_dask("a Dask executor")
        # In a list: scatter() would spread a dict or a tuple item by item.
        extra = {
            key: self.client.scatter([value], broadcast=True, hash=False)[0]
            for key, value in (shared or {}).items()
        }
        window = max(8, 4 * self.n_workers)
        source = enumerate(items)
        index: dict[str, int] = {}
        pending = dd.as_completed(loop=self.client.loop)

        def submit(count: int) -> None:
            for i, item in itertools.islice(source, count):
                fut = self.client.submit(fn, item, pure=False, **extra)
                index[fut.key] = i
                pending.add(fut)

        submit(window)
        try:
            for fut in pending:
                i = index.pop(fut.key)
                try:
                    value = fut.result()
                except Exception as exc:  # a task error, or KilledWorker after retries
                    value = exc
                fut.release()
                submit(1)
                yield i, value
        finally:
            pending.clear()

    def close(self) -> None:
        """Close the client and the cluster this executor started."""
        if not self.owns:
            return
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


Executor = InProcessExecutor | DaskExecutor


def make_executor(
    workers: int | None = None,
    scheduler: str | None = None,
    *,
    timeout: float = CONNECT_TIMEOUT,
    worker_timeout: float = WORKER_TIMEOUT,
) -> Executor:
    """The executor for ``--workers N`` / ``--scheduler ADDRESS`` (in-process for neither).

    Parameters
    ----------
    workers : int, optional
        Start a ``LocalCluster`` of this many worker processes, one thread each (at most
        :func:`max_workers`).
    scheduler : str, optional
        Address of a running scheduler, ``tcp://HOST:PORT`` (:func:`check_scheduler_address`).
    timeout : float s
        How long to try to reach ``scheduler`` before giving up with an :class:`InputError`.
    worker_timeout : float s
        How long to wait for ``scheduler`` to have at least one worker.
    """
    if workers is not None and scheduler is not None:
        raise InputError("give --workers N or --scheduler ADDRESS, not both")
    if workers is None and scheduler is None:
        return InProcessExecutor()
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"workers must be an integer >= 1, got {workers!r}")
        if workers > max_workers():
            raise InputError(
                f"--workers {workers}: a LocalCluster here takes at most {max_workers()} worker "
                f"processes ({WORKERS_PER_CPU} per CPU the process may use); for more, start "
                "workers on other machines and give --scheduler tcp://HOST:PORT"
            )
        dd = require_dask("--workers")
        # Worker processes print their own startup lines; keep the terminal for the progress bar.
        # The worker processes start with SIGINT ignored (inherited): Ctrl-C interrupts this
        # process, which saves its work and closes the cluster, instead of every worker printing
        # a KeyboardInterrupt traceback of its own.
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
        try:
            cluster = dd.LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # a free port: never "8787 is already in use"
                silence_logs=logging.ERROR,
            )
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
        return DaskExecutor(dd.Client(cluster, set_as_default=False), cluster)
    assert scheduler is not None
    check_scheduler_address(scheduler)
    dd = require_dask("--scheduler")
    try:
        client = dd.Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError(
            f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s "
            f"({' '.join(str(exc).split())}); is 'dask scheduler' running there?"
        ) from None
    try:
        client.wait_for_workers(1, timeout=worker_timeout)
    except (OSError, TimeoutError):
        client.close()
        raise InputError(
            f"the Dask scheduler at {scheduler} has no worker after {worker_timeout:g} s; "
            f"start one with 'dask worker {scheduler}'"
        ) from None
    return DaskExecutor(client, owns=True)
