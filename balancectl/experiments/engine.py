"""One way to run many runs: the batch engine that ``compare``, ``sweep``, ``max-push`` and the demo
share.

    from balancectl.experiments.engine import Task, make_engine
    with make_engine(workers=2) as engine:                    # local processes (the default)
        results = engine.run([Task(fn, ("a",)), Task(fn, ("b",))])
    results[0].data, results[0].error                        # what fn returned, or why not

A :class:`Task` is a module-level function (importable by a worker process) and its arguments,
plain data in and out: ``fn(*args)`` returns a dict. :meth:`BatchEngine.run` runs every task,
calls ``done(i, result)`` as each ends and returns the results in the order of the tasks. A task
that raises, or whose worker dies (a crash in the physics engine, ``os._exit``), gets
``TaskResult.error``; the other tasks go on.

Engines (:func:`make_engine`):

* :class:`LocalEngine` (the default): ``workers`` spawned processes (default one per core), one
  task each at a time; a dead worker is replaced. ``in_process=True`` runs the tasks in this
  process instead (``compare --workers 1``).
* :class:`DaskEngine` (``scheduler="dask"``: a ``distributed.LocalCluster`` on the loopback
  interface with Dask's temporary TLS credentials, so that another local user cannot submit
  tasks; ``scheduler="tcp://host:8786"`` or ``"tls://..."``: that existing cluster, whose security
  is its owner's: give it TLS, see the README). At most one task per worker thread is in flight.

Workers die with their parent (issue 20): a local worker sets Linux's parent-death signal
(``prctl(PR_SET_PDEATHSIG, SIGTERM)``, through ctypes) and watches a pipe whose other end only the
parent holds; when the parent dies (even by ``kill -9``) the worker gets SIGTERM, so its run closes
its log as ``interrupted``, and exits at the latest ``lifeline.ORPHAN_GRACE_S`` later. The local Dask
cluster's workers do the same (a worker plugin; they watch their parent's PID). Ctrl-C or SIGTERM
in the parent (:class:`balancectl.errors.Terminated`) is forwarded to the busy workers as the same
signal, their runs close as ``interrupted`` (``metrics.json`` beside each log), and the exception
propagates once they have ended (or :data:`STOP_GRACE_S` passed). A Dask task runs in a worker's
thread, which no signal reaches: the parent stops the runs of its tasks in flight through
``Client.run`` (:func:`.lifeline.stop_tasks`), and a local Dask worker's own SIGINT/SIGTERM (a
terminal's Ctrl-C reaches the whole process group) stops the runs in its threads
(:func:`.lifeline.stop_on_signals`); either way they close as on the local engine.
"""

from __future__ import annotations

import os
import signal
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from balancectl.errors import BalancectlError, Terminated
from balancectl.experiments.lifeline import guard

STOP_GRACE_S = 30.0  # [s] after Ctrl-C/SIGTERM, how long the parent waits for its workers' logs
# One BLAS/OpenMP thread per worker: there is a process per core already, and the matrices are
# small (n + 6 = 29 for iCub); more threads only fight over the cores. A value the user set is kept.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(*args)``, ``fn`` a module-level function returning a dict."""

    fn: Callable[..., dict[str, Any]]
    args: tuple[Any, ...] = ()
    name: str = "task"  # a key prefix (Dask)
    noun: str = "task"  # what a message calls it: "the worker running this point died"


@dataclass
class TaskResult:
    """What became of a task: its returned dict, or why there is none."""

    data: dict[str, Any] | None = None
    error: str | None = None


DoneFn = Callable[[int, TaskResult], None]


def call(task: Task) -> TaskResult:
    """Run ``task`` here; an exception becomes the result's error (it might not pickle)."""
    try:
        return TaskResult(task.fn(*task.args))
    except BalancectlError as exc:
        return TaskResult(error=str(exc))
    except Exception as exc:
        return TaskResult(error=f"{type(exc).__name__}: {exc}")


class BatchEngine:
    """The interface: ``start``, ``run``, ``close`` (a context manager), ``slots``."""

    workers: int = 1

    def __enter__(self) -> BatchEngine:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def description(self) -> str:
        raise NotImplementedError

    def start(self) -> None:
        """Start the workers (idempotent; :meth:`run` starts them when needed)."""

    def close(self) -> None:
        """Stop the workers (idempotent)."""

    def slots(self) -> int:
        """How many tasks run at once now (at least 1)."""
        return max(1, self.workers)

    def warm_up(self) -> None:
        """Import the runner (pinocchio, the plants) in every worker, so timings exclude it."""

    def run(self, tasks: Sequence[Task], done: DoneFn | None = None) -> list[TaskResult]:
        """Every task's result, in the order of ``tasks``; ``done(i, result)`` as each ends."""
        raise NotImplementedError


def make_engine(
    workers: int | None = None, scheduler: str | None = None, allowed_failures: int = 0
) -> BatchEngine:
    """:class:`LocalEngine` without a scheduler, :class:`DaskEngine` with one (``"dask"``: a local
    Dask cluster; an address: that cluster)."""
    if scheduler:
        return DaskEngine(workers, None if scheduler == "dask" else scheduler, allowed_failures)
    return LocalEngine(workers)


def n_workers(workers: int | None) -> int:
    """``workers`` (default ``os.cpu_count()``); raises BalancectlError below 1."""
    if workers is not None and workers < 1:
        raise BalancectlError(f"workers must be at least 1, got {workers}")
    return workers or os.cpu_count() or 1


# ------------------------------------------------------------------------------ the worker side
def _worker_main(conn: Any, reader: Any, parent: int) -> None:
    """A local worker: receive (fn, args), send back (data, error), until None or EOF."""
    guard(parent, reader)
    for name in THREAD_VARIABLES:  # before numpy is imported here
        os.environ.setdefault(name, "1")
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        if message is None:
            return
        result = call(Task(*message))
        try:
            conn.send((result.data, result.error))
        except (OSError, KeyboardInterrupt):
            return


def _import_runner() -> None:
    import balancectl.runner  # noqa: F401


# ------------------------------------------------------------------------------ local processes
class _Worker:
    """One spawned worker process, its task pipe and its watchdog pipe."""

    def __init__(self, ctx: Any) -> None:
        self.conn, child = ctx.Pipe()
        reader, self._lifeline = ctx.Pipe(duplex=False)  # the parent keeps the writing end only
        self.process = ctx.Process(
            target=_worker_main, args=(child, reader, os.getpid()), daemon=True
        )
        self.process.start()
        child.close()
        reader.close()
        self.task: int | None = None  # the index of the task it runs

    def stop(self, timeout: float = 5.0) -> None:
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(1.0)
        self.conn.close()
        self._lifeline.close()


class LocalEngine(BatchEngine):
    """``workers`` spawned processes on this machine (module docstring)."""

    def __init__(self, workers: int | None = None, in_process: bool = False) -> None:
        self.workers = n_workers(workers)
        self.in_process = in_process
        self._pool: list[_Worker] = []

    @property
    def description(self) -> str:
        if self.in_process:
            return "this process"
        return f"{self.workers} local worker process(es)"

    def start(self) -> None:
        if self.in_process or self._pool:
            return
        from multiprocessing import get_context

        ctx = get_context("spawn")
        self._pool = [_Worker(ctx) for _ in range(self.workers)]

    def close(self) -> None:
        pool, self._pool = self._pool, []
        for w in pool:
            w.stop()

    def warm_up(self) -> None:
        if self.in_process:
            _import_runner()
            return
        self.run([Task(_warm, ()) for _ in range(self.workers)])

    def run(self, tasks: Sequence[Task], done: DoneFn | None = None) -> list[TaskResult]:
        results: list[TaskResult | None] = [None] * len(tasks)

        def finish(i: int, result: TaskResult) -> None:
            results[i] = result
            if done is not None:
                done(i, result)

        if self.in_process:
            for i, task in enumerate(tasks):
                finish(i, call(task))
        elif tasks:
            self.start()
            try:
                self._dispatch(tasks, finish)
            except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM as Terminated
                self._interrupt(signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)
                raise
        return [r if r is not None else TaskResult(error="not run") for r in results]

    def _dispatch(self, tasks: Sequence[Task], finish: Callable[[int, TaskResult], None]) -> None:
        """Keep every worker busy until each task has a result; replace dead workers."""
        from multiprocessing import get_context
        from multiprocessing.connection import wait

        pending = deque(range(len(tasks)))
        left = len(tasks)
        while left:
            for k, w in enumerate(self._pool):
                if w.task is None and pending:
                    if not w.process.is_alive():
                        w.stop(0.0)
                        self._pool[k] = w = _Worker(get_context("spawn"))
                    w.task = pending.popleft()
                    t = tasks[w.task]
                    w.conn.send((t.fn, t.args))
            busy = [w for w in self._pool if w.task is not None]
            wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for w in self._pool:
                if w.task is None:
                    continue
                result = self._collect(w, tasks[w.task].noun)
                if result is None:
                    continue
                i, w.task = w.task, None
                left -= 1
                finish(i, result)  # a dead worker is replaced when it gets its next task

    @staticmethod
    def _collect(w: _Worker, noun: str) -> TaskResult | None:
        """The busy worker's result if it has one (or its death), else None."""
        try:
            if w.conn.poll():
                data, error = w.conn.recv()
                return TaskResult(data, error)
        except (EOFError, OSError):
            pass
        else:
            if w.process.is_alive():
                return None
        w.process.join(1.0)
        return TaskResult(
            error=f"the worker running this {noun} died (exit code {w.process.exitcode})"
        )

    def _interrupt(self, signum: int) -> None:
        """Forward ``signum`` to the busy workers and wait for their runs to close their logs."""
        busy = [w for w in self._pool if w.task is not None]
        for w in busy:
            try:
                os.kill(w.process.pid, signum)  # type: ignore[arg-type]
            except (OSError, TypeError):
                pass
        deadline = time.monotonic() + STOP_GRACE_S
        for w in busy:
            while time.monotonic() < deadline:
                try:
                    if w.conn.poll(0.1):
                        w.conn.recv()
                        break
                except (EOFError, OSError):
                    break
                except KeyboardInterrupt:  # a second Ctrl-C: stop waiting
                    deadline = 0.0
            w.task = None
        self.close()


def _warm() -> dict[str, Any]:
    _import_runner()
    return {}


# ---------------------------------------------------------------------------------------- Dask
class DaskEngine(BatchEngine):
    """A Dask client on a ``LocalCluster`` it starts (TLS, loopback) or on an existing scheduler,
    running tasks at most one per worker thread at a time (module docstring)."""

    def __init__(
        self, workers: int | None = None, scheduler: str | None = None, allowed_failures: int = 0
    ) -> None:
        if allowed_failures < 0:
            raise BalancectlError(f"allowed_failures must be >= 0, got {allowed_failures}")
        self.workers = n_workers(workers)
        self.scheduler = scheduler
        self.allowed_failures = allowed_failures
        self.client: Any = None
        self.cluster: Any = None

    @property
    def description(self) -> str:
        if self.scheduler:
            return f"Dask scheduler {self.scheduler}"
        return f"a local Dask cluster (TLS) of {self.workers} worker process(es)"

    def start(self) -> None:
        if self.client is not None:
            return
        from distributed import Client

        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout="10s")
            except Exception as exc:  # OSError, TimeoutError, ValueError for a bad address
                raise BalancectlError(
                    f"cannot reach the Dask scheduler at {self.scheduler}: {exc}"
                ) from exc
            return
        self.cluster = _local_cluster(self.workers, self.allowed_failures)
        self.client = Client(self.cluster)
        from balancectl.experiments.dask_plugin import DieWithParent

        self.client.register_plugin(DieWithParent())
        self.client.wait_for_workers(self.workers, timeout=120)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def slots(self) -> int:
        """Worker threads now connected (at least 1, so that a task is always in flight)."""
        if self.client is None:
            return self.workers
        try:
            return max(1, sum(self.client.nthreads().values()))
        except Exception:  # the scheduler is busy or restarting a worker: keep one in flight
            return 1

    def warm_up(self) -> None:
        self.start()
        self.client.run(_import_runner)

    def run(self, tasks: Sequence[Task], done: DoneFn | None = None) -> list[TaskResult]:
        """As :meth:`BatchEngine.run`; Ctrl-C or SIGTERM stops the runs in flight, which close
        their logs as ``interrupted`` (:meth:`_interrupt`), then raises it (closing a local
        cluster then stops its workers)."""
        from distributed import as_completed

        results: list[TaskResult | None] = [None] * len(tasks)
        if not tasks:
            return []
        self.start()
        pending = deque(range(len(tasks)))
        in_flight: dict[Any, int] = {}
        queue = as_completed()

        def submit_more() -> None:
            while pending and len(in_flight) < self.slots():
                i = pending.popleft()
                t = tasks[i]
                key = f"{t.name}-{os.urandom(4).hex()}"
                future = self.client.submit(t.fn, *t.args, pure=False, key=key)
                in_flight[future] = i
                queue.add(future)

        try:
            submit_more()
            for future in queue:
                i = in_flight.pop(future)
                results[i] = _dask_result(future, tasks[i].noun)
                if done is not None:
                    done(i, results[i])  # type: ignore[arg-type]
                submit_more()
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM as Terminated
            self._interrupt(
                in_flight, signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
            )
            raise
        except BaseException:
            for future in in_flight:
                future.cancel()
            raise
        return [r if r is not None else TaskResult(error="not run") for r in results]

    def _interrupt(self, in_flight: dict[Any, int], signum: int) -> None:
        """Stop the runs of the tasks in flight as ``signum`` would (their worker threads never
        see the signal: :func:`.lifeline.stop_tasks` on every worker) and wait for them to close
        their logs (:data:`STOP_GRACE_S` at most, or until a second Ctrl-C); then cancel them."""
        from distributed import wait

        from balancectl.experiments.lifeline import stop_tasks

        futures = list(in_flight)
        try:
            self.client.run(stop_tasks, [f.key for f in futures], int(signum), wait=True)
            wait(futures, timeout=STOP_GRACE_S)
        except KeyboardInterrupt:  # a second Ctrl-C: stop waiting
            pass
        except Exception:  # a worker gone, the wait timed out: the logs say what they can
            pass
        for future in futures:
            future.cancel()


def _local_cluster(workers: int, allowed_failures: int) -> Any:
    """A LocalCluster on 127.0.0.1 with temporary TLS credentials (``security=True``)."""
    import logging

    import dask
    from distributed import LocalCluster

    # One BLAS thread per worker process: distributed's nanny sets OMP_NUM_THREADS,
    # OPENBLAS_NUM_THREADS and MKL_NUM_THREADS to 1 (distributed.nanny.pre-spawn-environ).
    config = {
        "distributed.scheduler.allowed-failures": allowed_failures,
        # One task per thread on a worker: a death then touches one task only.
        "distributed.scheduler.worker-saturation": 1.0,
    }
    with dask.config.set(config):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",  # loopback only
            dashboard_address="127.0.0.1:0",  # an ephemeral loopback port, never 8787
            security=True,  # Security.temporary(): a self-signed CA and key for this cluster only
            silence_logs=logging.CRITICAL,  # a dead worker is reported per task instead
        )


def _dask_result(future: Any, noun: str) -> TaskResult:
    from distributed import KilledWorker

    try:
        data = future.result()
    except KilledWorker as exc:
        return TaskResult(error=f"the worker running this {noun} died ({exc})")
    except Exception as exc:
        return TaskResult(error=f"{type(exc).__name__}: {exc}")
    return TaskResult(data)
