"""The sweep options of the heavy commands: ``--scheduler``, ``--workers``, ``--resume``.

``stickslip calibrate``, ``stickslip errormap`` and ``stickslip study`` add them with
:func:`add_arguments`, check them with :func:`scheduler` before any work, and run their tasks in
:func:`sweeper` (see :mod:`stickslip_mj.core.sweep`).
"""

from __future__ import annotations

import argparse
import contextlib
import pathlib
import sys
from collections.abc import Iterator

from stickslip_mj.cli import _args
from stickslip_mj.core.sweep import (
    CLUSTER_INSTALL,
    Scheduler,
    Sweeper,
    open_sweeper,
    parse_scheduler,
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--scheduler``, ``--workers`` and ``--resume`` to a command's parser."""
    p.add_argument("--scheduler", default="threads", metavar="{threads,local,ADDRESS}",
                   help="where the runs go: threads (default: this process's rollout threads), "
                        "local (a Dask LocalCluster, one process per core), or the address of "
                        f"a running Dask scheduler, e.g. tcp://host:8786 ({CLUSTER_INSTALL})")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of --scheduler local (default: one per core)")
    p.add_argument("--allow-long", action="store_true",
                   help="run a job estimated to take over an hour (the estimate is printed "
                        "before every run)")
    p.add_argument("--resume", metavar="DIR",
                   help="keep each finished task's result in DIR; after Ctrl-C, the same "
                        "command with the same DIR computes only what is missing")


def scheduler(args: argparse.Namespace) -> Scheduler:
    """The checked scheduler of the parsed options (``--nthread`` where the command has one).

    Raises:
        UserError: a bad --scheduler, --workers or --resume.
    """
    nthread = _args.threads("--nthread", getattr(args, "nthread", 0))
    sched = parse_scheduler(args.scheduler, workers=args.workers, nthread=nthread)
    if args.resume is not None:
        _args.output_dir("--resume", args.resume)
    return sched


def resume_dir(args: argparse.Namespace) -> pathlib.Path | None:
    """The ``--resume`` folder, or None."""
    return None if args.resume is None else pathlib.Path(args.resume)


@contextlib.contextmanager
def sweeper(sched: Scheduler) -> Iterator[Sweeper]:
    """The sweeper of ``sched``; where it runs (and its dashboard) goes to stderr."""
    with open_sweeper(sched, announce=lambda line: print(line, file=sys.stderr)) as sw:
        yield sw
