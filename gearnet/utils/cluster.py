"""Where the tasks of a long job run: this process, a pool of local processes, or a Dask cluster.

One executor for every generator and study: :func:`task_executor` opens it and its
:meth:`TaskExecutor.map` yields each task's result **in submission order**, whatever ran it, so
the caller writes results as they arrive through one code path (the store writer, its temporary
file and its content hash are the same for every executor).

``cluster.address`` (:class:`ClusterSettings`) picks it:

* ``null`` -- one machine, as before: ``n_jobs`` processes (``spawn``, SIGINT ignored in the
  workers) or, with ``n_jobs=1``, this process;
* ``local:N`` -- a Dask ``LocalCluster`` of N single-threaded worker processes, started here and
  stopped when the block ends;
* ``tcp://host:port`` -- an existing Dask scheduler (``dask scheduler``; ``dask-jobqueue`` on
  SLURM/PBS).  The scheduler is reached, a worker awaited and the workers' gearnet checked before
  any work starts; one line names the address and what was tried when that fails.

On Dask at most ``8 x workers`` tasks are submitted and not yet handed on, so the results waiting
for the writer do not pile up (memory per worker and at the writer stays flat), while a slow task
at the head of the order does not leave the other workers idle.  A worker lost mid-task has its
task re-run elsewhere by the scheduler (tasks are pure functions of their arguments).  Leaving
the block early (an error, Ctrl-C, SIGTERM) cancels the tasks still queued.  Dask distributed is
imported only here and only for a cluster address: a user without a cluster installs nothing
(``pip install gearnet[cluster]`` otherwise).  See docs/cluster.md.
"""

from __future__ import annotations

import contextlib
import logging
import re
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["ClusterSettings", "TaskExecutor", "task_executor", "single_threaded", "show_line", "ClusterError"]

log = logging.getLogger("gearnet.cluster")

_LOCAL = re.compile(r"^local:(\d+)$")
_TCP = re.compile(r"^(tcp|tls)://[^\s:/]+:\d+$")


class ClusterError(ConnectionError):
    """A cluster that cannot be used: Dask not installed, the scheduler unreachable, no worker, or
    workers without this gearnet (an ``OSError``: the commands print it as one line)."""


@dataclass(frozen=True)
class ClusterSettings:
    """The ``cluster`` config group, checked.

    Parameters
    ----------
    address : str or None
        ``None`` (one machine), ``local:N`` or ``tcp://host:port``.
    connect_timeout_s : float
        How long to try to reach the scheduler of a ``tcp://`` address.
    worker_timeout_s : float
        How long to wait for the first worker (a batch system may start them late).
    """

    address: str | None = None
    connect_timeout_s: float = 10.0
    worker_timeout_s: float = 60.0

    @classmethod
    def from_mapping(cls, cluster: Mapping[str, Any] | None) -> ClusterSettings:
        """The settings of a plain ``cluster`` mapping (None or empty: one machine).

        Raises
        ------
        ValueError
            A key or value out of range, naming it and what was expected.
        """
        c = dict(cluster or {})
        unknown = sorted(set(c) - {"address", "connect_timeout_s", "worker_timeout_s"})
        if unknown:
            raise ValueError(f"cluster.{unknown[0]}: no such key (expected address, connect_timeout_s, "
                             f"worker_timeout_s)")
        address = c.get("address")
        if address is not None:
            address = str(address).strip()
            m = _LOCAL.match(address)
            if not (m and int(m.group(1)) >= 1) and not _TCP.match(address):
                raise ValueError(f"cluster.address = {address!r}: expected null (one machine), local:N (N >= 1 "
                                 f"Dask workers started here) or tcp://host:port (a running Dask scheduler)")
        out = {}
        for key in ("connect_timeout_s", "worker_timeout_s"):
            v = c.get(key, getattr(cls, key))
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise ValueError(f"cluster.{key} = {v!r}: expected a number of seconds > 0")
            out[key] = float(v)
        return cls(address, **out)

    @property
    def local_workers(self) -> int | None:
        """N of ``local:N``; None for any other address."""
        m = _LOCAL.match(self.address or "")
        return int(m.group(1)) if m else None


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """BLAS/OpenMP thread pools limited to one thread within the block (where threadpoolctl is)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        yield
        return
    limit = threadpool_limits(1)
    try:
        yield
    finally:
        limit.unregister()


class TaskExecutor:
    """Runs ``fn(arg)`` for each argument and yields the results in order (:meth:`map`).

    ``kind`` is ``"serial"``, ``"pool"`` or ``"dask"``; ``workers`` how many run at once;
    ``description`` the line naming it (``cluster tcp://127.0.0.1:8786: 2 workers``)."""

    def __init__(self, kind: str, workers: int, description: str, *, pool=None, client=None,
                 serial_threads_one: bool = False) -> None:
        self.kind, self.workers, self.description = kind, workers, description
        self._pool, self._client, self._one = pool, client, serial_threads_one
        self._open: list = []
        #: Dask: tasks submitted and not yet handed to the caller (their results wait on the
        #: workers); wide enough that a slow task at the head of the order does not idle the rest
        self.window = max(16, 8 * workers)

    def close(self) -> None:
        """Stop every :meth:`map` not read to its end (its queued tasks cancelled)."""
        while self._open:
            self._open.pop().close()

    def map(self, fn: Callable[[Any], Any], args: Iterable[Any]) -> Iterator[Any]:
        """``fn(arg)`` for every ``arg``, yielded in the order of ``args``.

        Parameters
        ----------
        fn : callable
            A module-level function (it travels to the workers by reference).
        args : iterable
            The tasks' arguments (picklable).

        Yields
        ------
        object
            ``fn(arg)``, in order; an exception of a task is raised here.
        """
        if self.kind == "pool":
            yield from self._pool.imap(fn, args)
        elif self.kind == "dask":
            inner = self._dask_map(fn, args)
            self._open.append(inner)
            yield from inner
        else:
            with single_threaded() if self._one else contextlib.nullcontext():
                for a in args:
                    yield fn(a)

    def _dask_map(self, fn, args) -> Iterator[Any]:
        client = self._client
        window = self.window
        pending: deque = deque()
        it = iter(args)
        try:
            for a in it:
                pending.append(client.submit(fn, a, pure=False))
                if len(pending) >= window:
                    break
            while pending:
                fut = pending.popleft()
                result = fut.result()
                fut.release()
                for a in it:  # keep the window full
                    pending.append(client.submit(fn, a, pure=False))
                    break
                yield result
        finally:
            if pending:
                client.cancel(list(pending), force=True)


def _probe() -> tuple[str, str]:
    """Run on every worker: its gearnet version and where it is imported from."""
    import gearnet

    return gearnet.__version__, str(gearnet.__file__)


def show_line(line: str) -> None:
    """Write a line above the progress bars on stderr (the first line of a cluster's work)."""
    from tqdm import tqdm

    tqdm.write(line, file=sys.stderr)


@contextlib.contextmanager
def task_executor(settings: ClusterSettings | None, n_jobs: int = 1, n_tasks: int | None = None, *,
                  initializer: Callable[[], None] | None = None, serial_threads_one: bool = False,
                  announce: Callable[[str], None] | None = None) -> Iterator[TaskExecutor]:
    """The executor of ``settings`` (see the module docstring), closed when the block ends.

    Parameters
    ----------
    settings : ClusterSettings or None
        ``cluster.address`` and its timeouts; None or no address: one machine.
    n_jobs : int
        Processes on one machine (no address): ``> 1`` a process pool of ``min(n_jobs, n_tasks)``.
    n_tasks : int, optional
        How many tasks follow (a pool larger than that is not started; one task runs here).
    initializer : callable, optional
        Run once in each pool process (Dask workers set their thread limits themselves).
    serial_threads_one : bool
        In this process, limit BLAS/OpenMP to one thread while the tasks run (as the workers do).
    announce : callable, optional
        Receives the line naming a Dask cluster before any work starts (:func:`show_line` where
        progress is shown); None: the line goes to the ``gearnet.cluster`` logger (info).

    Raises
    ------
    ClusterError
        Dask distributed is not installed, the scheduler cannot be reached, no worker came, or
        the workers cannot import gearnet (one line naming ``cluster.address`` and what was tried).
    """
    address = settings.address if settings is not None else None
    if address is None:
        jobs = min(n_jobs, n_tasks) if n_tasks is not None else n_jobs
        if jobs > 1:
            import multiprocessing

            from gearnet.utils.interrupts import quiet_pool

            with quiet_pool(multiprocessing.get_context("spawn"), jobs, initializer=initializer) as pool:
                ex = TaskExecutor("pool", jobs, f"{jobs} local processes", pool=pool)
                yield ex
        else:
            yield TaskExecutor("serial", 1, "this process", serial_threads_one=serial_threads_one)
        return
    try:
        import distributed
    except ImportError:
        raise ClusterError(f"cluster.address = {address!r} needs Dask distributed: install gearnet[cluster] "
                          f"(pip install 'gearnet[cluster]')") from None
    with contextlib.ExitStack() as stack:
        n_local = settings.local_workers
        if n_local is not None:
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=n_local, threads_per_worker=1, processes=True, dashboard_address=":0",
                silence_logs=logging.ERROR))
            target, where = cluster, f"cluster {address} ({cluster.scheduler_address})"
        else:
            target, where = address, f"cluster {address}"
        try:
            client = stack.enter_context(distributed.Client(target, timeout=settings.connect_timeout_s,
                                                            set_as_default=False))
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"cluster.address = {address!r}: no Dask scheduler answered (tried to connect to "
                               f"{address} for {settings.connect_timeout_s:g} s: {exc}); start one with "
                               f"`dask scheduler` or set cluster.address=null") from None
        try:
            client.wait_for_workers(1, timeout=settings.worker_timeout_s)
        except (OSError, TimeoutError):
            raise ClusterError(f"cluster.address = {address!r}: the scheduler answered but no worker joined "
                               f"within cluster.worker_timeout_s={settings.worker_timeout_s:g} s; start one with "
                               f"`dask worker {client.scheduler.address}`") from None
        _check_workers(client, address)
        n = len(client.scheduler_info(n_workers=-1)["workers"])
        line = f"{where}: {n} worker{'s' if n != 1 else ''}"
        (announce or log.info)(line)
        ex = TaskExecutor("dask", n, line, client=client)
        try:
            yield ex
        finally:  # before the client closes: the tasks not yet read are cancelled
            ex.close()


def _check_workers(client, address: str) -> None:
    """Every worker imports gearnet, of this version."""
    import gearnet

    try:
        found = client.run(_probe)
    except Exception as exc:  # the function's module does not unpickle there
        raise ClusterError(f"cluster.address = {address!r}: the workers cannot import gearnet ({exc}); install "
                           f"gearnet on them, or start them with PYTHONPATH naming this checkout") from None
    bad = {w: v for w, (v, _) in found.items() if v != gearnet.__version__}
    if bad:
        w, v = next(iter(bad.items()))
        raise ClusterError(f"cluster.address = {address!r}: worker {w} runs gearnet {v}, this process "
                           f"{gearnet.__version__}; the same version everywhere gives the same store")
