"""One layer for independent tasks: the local rollout threads, or a Dask cluster.

A sweep is a list of task specs and one task function ``fn(spec, *, nthread, progress)``. A spec
is a small picklable frozen dataclass (a preset, drive commands, settings: never an MjModel), and
a task's result depends on its spec alone, so a sweep gives the same bits wherever its tasks run.
:func:`open_sweeper` gives a :class:`Sweeper` for a :class:`Scheduler`:

* ``threads`` (the default) runs the tasks in this process, on daemon threads that spend their
  time in MuJoCo's C stepping with the GIL released: up to ``nthread`` tasks at once, each with
  ``nthread // running`` rollout threads of its own;
* ``local`` starts a :class:`distributed.LocalCluster` on loopback (one process per worker, one
  thread each, as many workers as cores unless told);
* an address such as ``tcp://host:8786`` joins a running Dask scheduler (a dask-jobqueue SLURM
  or PBS cluster, Kubernetes). Each worker builds the models its tasks name once and keeps them.

:meth:`Sweeper.run` returns the results in task order, reports progress as tasks complete, and
with ``resume=DIR`` keeps each finished task's result in DIR (:mod:`stickslip_mj.core.resume`): a
sweep interrupted by Ctrl-C and run again with the same DIR computes only the tasks that are
missing, and a sweep with other settings refuses DIR. ``distributed`` is optional
(``pip install 'stickslip_mj[cluster]'``); without it only ``threads`` is available.

This module knows nothing of the physics or the maps: the task functions come from above.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import queue
import re
import threading
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from stickslip_mj.core.errors import UserError
from stickslip_mj.core.resume import ResumeStore, fingerprint

THREADS = "threads"
LOCAL = "local"
SCHEDULERS = (THREADS, LOCAL)
"""The named schedulers; anything else given to ``--scheduler`` must be an address."""

CONNECT_TIMEOUT = 4.0
"""Seconds to wait for a scheduler at an address: a bad address fails within 10 s, start-up
included (about 3 s here), and a scheduler on a network answers in well under a second."""

CLUSTER_INSTALL = "pip install 'stickslip_mj[cluster]'"
"""How to get the optional ``distributed`` package."""

MAX_WORKERS = 1024
"""Most local-cluster workers a sweep may ask for."""

MAX_THREADS = 256
"""Most worker threads a command or the environment may ask for (more than simulations or cores
buy nothing)."""

_ADDRESS = re.compile(r"^(tcp|tls|ws|wss)://\[?[A-Za-z0-9_.:-]+\]?:[0-9]{1,5}/?$")
_POLL = 0.1  # s: how often a waiting sweep wakes up to report progress (and see Ctrl-C)
_JOIN = 60.0  # s: the longest a stopped sweep waits for a task that reports no progress


class _Stopped(Exception):
    """Raised in a running task, at its next progress report, when its sweep has stopped."""


class TaskFunction(Protocol):
    """What a sweep runs for each spec; its result must depend on ``spec`` alone."""

    def __call__(self, spec: Any, /, *, nthread: int,
                 progress: Callable[[float], None] | None) -> Any:
        """Run one task with ``nthread`` rollout threads; ``progress`` gets its share done."""


@dataclass(frozen=True)
class Scheduler:
    """Where a sweep runs (the ``--scheduler`` / ``--workers`` / ``--nthread`` options).

    Attributes:
        kind: ``"threads"``, ``"local"`` or ``"address"``.
        address: the scheduler's address for ``"address"`` (e.g. ``tcp://host:8786``).
        workers: local-cluster workers (0: one per core).
        nthread: threads for ``"threads"`` (0: all cores).
    """

    kind: str = THREADS
    address: str | None = None
    workers: int = 0
    nthread: int = 0


def parse_scheduler(text: str, *, workers: int | None = None, nthread: int = 0) -> Scheduler:
    """The scheduler named by ``--scheduler`` (and ``--workers``, ``--nthread``).

    Args:
        text: ``threads``, ``local`` or a scheduler address ``PROTOCOL://HOST:PORT``
            (tcp, tls, ws or wss).
        workers: local-cluster workers, 1..MAX_WORKERS (None: one per core); only for ``local``.
        nthread: threads for ``threads`` (0: all cores).

    Returns:
        The scheduler.

    Raises:
        UserError: anything else, or ``--workers`` with another scheduler than ``local``.
    """
    text = str(text).strip()
    if text in SCHEDULERS:
        kind, address = text, None
    elif _ADDRESS.match(text):
        kind, address = "address", text
    else:
        raise UserError(f"--scheduler {text!r} is not accepted; give threads, local, or a Dask "
                        f"scheduler address such as tcp://host:8786")
    if workers is not None:
        if kind != LOCAL:
            raise UserError(f"--workers {workers!r} is for --scheduler local; with {text} the "
                            f"{'--nthread option' if kind == THREADS else 'cluster'} sets the "
                            f"parallelism")
        if isinstance(workers, bool) or not isinstance(workers, int) or \
                not 1 <= workers <= MAX_WORKERS:
            raise UserError(f"--workers {workers!r} is not accepted; give an integer from 1 to "
                            f"{MAX_WORKERS}")
    return Scheduler(kind, address, int(workers or 0), int(nthread))


def _distributed():
    """The ``distributed`` module, or a UserError saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise UserError(f"--scheduler local and scheduler addresses need the optional package "
                        f"'distributed'; install it with {CLUSTER_INSTALL}") from None
    return distributed


# --- the sweepers ------------------------------------------------------------------------------

class Sweeper:
    """Runs the tasks of a sweep somewhere (see :func:`open_sweeper`); use :meth:`run`.

    Attributes:
        description: where the tasks run, in words.
        dashboard: the Dask dashboard's address, or None.
        workers: how many tasks run at once.
    """

    description: str = ""
    dashboard: str | None = None
    workers: int = 1

    def run(self, fn: TaskFunction, specs: Sequence[Any], *,
            progress: Callable[[float], None] | None = None,
            resume: str | os.PathLike | None = None, result_type: type | None = None,
            settings: Mapping[str, Any] | None = None) -> list:
        """Run ``fn`` on every spec and return the results in task order.

        Args:
            fn: the task function (importable by name where the tasks run).
            specs: the task specs.
            progress: called (in the calling thread) with the share of tasks done.
            resume: a folder that keeps each finished result; tasks found there are not run.
            result_type: the results' dataclass (needed with ``resume``).
            settings: the sweep's settings in words, recorded in ``resume`` and named when a
                folder made with other settings is refused.

        Returns:
            One result per spec, in the order of ``specs``.

        Raises:
            UserError: a refused resume folder, or a task's UserError.
            KeyboardInterrupt: Ctrl-C; the finished tasks are kept in ``resume``.
        """
        specs = list(specs)
        n = len(specs)
        store = None
        if resume is not None:
            if result_type is None:
                raise TypeError("a resumable sweep needs result_type")
            store = ResumeStore(resume, fn, specs, result_type, settings=settings)
        results: list[Any] = [None] * n
        pending = []
        for i in range(n):
            hit = store.load(i) if store is not None else None
            if hit is None:
                pending.append(i)
            else:
                results[i] = hit
        done = n - len(pending)
        shown = [0.0]

        def report(partial: float = 0.0) -> None:
            if progress is not None and n:
                shown[0] = max(shown[0], min(1.0, (done + partial) / n))  # never backwards
                progress(shown[0])

        report()
        completed = self._completed(fn, [(i, specs[i]) for i in pending], report)
        with contextlib.closing(completed):  # Ctrl-C here stops the tasks not yet finished
            for i, result in completed:
                results[i] = result
                if store is not None:
                    store.save(i, result)
                done += 1
                report()
        return results

    def _completed(self, fn: TaskFunction, tasks: list[tuple[int, Any]],
                   report: Callable[[float], None]) -> Iterator[tuple[int, Any]]:
        """Yield (index, result) as tasks finish; ``report`` gets the running tasks' shares."""
        raise NotImplementedError


class ThreadSweeper(Sweeper):
    """Runs the tasks in this process on daemon threads (MuJoCo steps with the GIL released).

    On Ctrl-C or an error the running tasks are stopped at their next progress report (a
    rollout reports after every step chunk) and waited for, so none is left in C code.

    Args:
        nthread: threads in all (0: all cores); with fewer tasks than threads each task gets
            several rollout threads.
    """

    def __init__(self, nthread: int = 0):
        self.nthread = int(nthread) or (os.cpu_count() or 1)
        self.workers = self.nthread
        self.description = f"{self.nthread} local thread{'s' * (self.nthread != 1)}"

    def _completed(self, fn, tasks, report):
        if not tasks:
            return
        pool = min(self.nthread, len(tasks))
        per_task = max(1, self.nthread // pool)
        todo: queue.SimpleQueue = queue.SimpleQueue()
        for item in tasks:
            todo.put(item)
        out: queue.SimpleQueue = queue.SimpleQueue()
        shares = [0.0] * pool  # the share done of the task each thread is running
        stop = threading.Event()

        def work(k: int) -> None:
            def part(share: float) -> None:
                if stop.is_set():
                    raise _Stopped
                shares[k] = float(share)

            while not stop.is_set():
                try:
                    i, spec = todo.get_nowait()
                except queue.Empty:
                    return
                try:
                    result = fn(spec, nthread=per_task, progress=part)
                except _Stopped:
                    return
                except BaseException as exc:  # KeyboardInterrupt too: the caller re-raises it
                    out.put((i, False, exc))
                    return
                shares[k] = 0.0
                out.put((i, True, result))

        threads = [threading.Thread(target=work, args=(k,), daemon=True, name=f"sweep-{k}")
                   for k in range(pool)]
        for t in threads:
            t.start()
        left = len(tasks)
        try:
            while left:
                try:
                    i, ok, value = out.get(timeout=_POLL)
                except queue.Empty:
                    report(sum(shares))
                    continue
                if not ok:
                    raise value
                left -= 1
                yield i, value
        finally:
            # Done, Ctrl-C or an error: start no more tasks, and stop the running ones at their
            # next progress report (a step chunk), so that no thread is left in MuJoCo's C code
            # when the interpreter exits.
            stop.set()
            for t in threads:
                t.join(_JOIN)


class DaskSweeper(Sweeper):
    """Runs the tasks on a Dask cluster through ``client``, one future per task.

    A worker that dies is replaced by the scheduler and its tasks run again elsewhere; the
    result does not change, since a task's result depends only on its spec.

    Args:
        client: a connected ``distributed.Client``.
        description: where the tasks run, in words.
    """

    def __init__(self, client, description: str):
        self.client = client
        self.description = description
        info = client.scheduler_info()
        self.workers = max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))
        self.dashboard = client.dashboard_link if "dashboard" in info.get("services", {}) \
            else None

    def _completed(self, fn, tasks, report):
        distributed = _distributed()
        if not tasks:
            return
        tag = fingerprint(fn, [s for _, s in tasks])[:16]
        futures = {}
        for i, spec in tasks:
            fut = self.client.submit(_run_on_worker, fn, spec, key=f"sweep-{tag}-{i}",
                                     pure=False)
            futures[fut.key] = (i, fut)
        try:
            for fut in distributed.as_completed([f for _, f in futures.values()]):
                i, _ = futures[fut.key]
                yield i, fut.result()
        finally:
            self.client.cancel([f for _, f in futures.values()])


def _run_on_worker(fn: TaskFunction, spec: Any) -> Any:
    """One task on a Dask worker: one rollout thread per worker thread, no progress."""
    return fn(spec, nthread=1, progress=None)


@contextlib.contextmanager
def open_sweeper(scheduler: Scheduler | str = THREADS, *,
                 announce: Callable[[str], None] | None = None,
                 silence_logs: bool = True) -> Iterator[Sweeper]:
    """A sweeper for ``scheduler``, closed (its local cluster stopped) on exit.

    Args:
        scheduler: a :class:`Scheduler` or its ``--scheduler`` text.
        announce: called with one line saying where the tasks run (and the dashboard link
            when there is one).
        silence_logs: keep the cluster's log lines below warnings off the terminal.

    Yields:
        The sweeper.

    Raises:
        UserError: ``distributed`` missing for ``local`` or an address, or no scheduler reached
            at the address within :data:`CONNECT_TIMEOUT`.
    """
    if isinstance(scheduler, str):
        scheduler = parse_scheduler(scheduler)
    if scheduler.kind == THREADS:
        yield ThreadSweeper(scheduler.nthread)
        return
    distributed = _distributed()
    import logging

    level = logging.ERROR if silence_logs else logging.INFO
    with contextlib.ExitStack() as stack:
        if scheduler.kind == LOCAL:
            n = scheduler.workers or (os.cpu_count() or 1)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                # The dashboard on a free port the OS picks: Dask's default (8787, or "another"
                # when it is taken) races with a second sweep starting at the same moment
                # ("Cluster failed to start: Port 8787 is already in use", seen with two test
                # workers). The announced link names the port.
                cluster = stack.enter_context(distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address="127.0.0.1:0", silence_logs=level))
                client = stack.enter_context(distributed.Client(cluster))
            where = f"a local Dask cluster of {n} worker process{'es' * (n != 1)}"
        else:
            try:
                client = stack.enter_context(distributed.Client(
                    scheduler.address, timeout=CONNECT_TIMEOUT))
            except (OSError, TimeoutError) as exc:
                reason = " ".join(str(exc).split()) or type(exc).__name__
                raise UserError(f"--scheduler {scheduler.address}: no Dask scheduler answered "
                                f"within {CONNECT_TIMEOUT:g} s ({reason[:200]})") from None
            where = f"the Dask scheduler at {scheduler.address}"
        sweeper = DaskSweeper(client, where)
        if scheduler.kind == LOCAL and importlib.util.find_spec("bokeh") is None:
            sweeper.dashboard = None  # its page would only say that it needs bokeh
        if announce is not None:
            announce(f"sweep on {where}"
                     + (f"; dashboard {sweeper.dashboard}" if sweeper.dashboard else ""))
        yield sweeper
