"""Forked worker processes for the jobs: a map of zero-argument callables and the machine's core count."""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

from harness import stops


def machine_cores() -> int:
    """The cores this process may run on (its affinity, where the system says)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


_CALLS: list = []  # forked_map's callables, inherited by its forked workers


def _call(index: int):
    return _CALLS[index]()


def forked_map(calls: list, workers: int) -> list:
    """Results of zero-argument callables, in order, run in up to ``workers`` forked processes
    (they inherit this process's memory, so only the results are pickled: outputs written from
    the runs, which are large); in this process for one worker. The workers ignore stop signals
    and die with this process; a stop signal here (outside the writes, where it is only noted:
    harness.stops) drops the calls not finished and ends the workers at once."""
    global _CALLS
    if workers <= 1 or len(calls) <= 1:
        return [call() for call in calls]
    _CALLS = calls
    pool = ProcessPoolExecutor(min(workers, len(calls)), mp_context=multiprocessing.get_context("fork"),
                               initializer=_quiet_worker, initargs=(os.getpid(),))
    try:
        results = list(pool.map(_call, range(len(calls))))
    except BaseException:
        processes = list((pool._processes or {}).values())  # noqa: SLF001 - the executor has no public kill
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.kill()
        raise
    finally:
        _CALLS = []
    pool.shutdown(wait=True)
    return results


def _quiet_worker(parent: int) -> None:
    stops.die_with_parent(parent)
    stops.ignore()
