"""Run a sweep's cases on Dask: a local cluster (one worker per core) or an existing one.

Each case is one task (:func:`~uam_experiments.sweeps.sweep_case.run_case`, offline and
deterministic, one thread: the offline runner is single-threaded, so a worker per core).
Rows are appended to the table as the cases end, so an interrupted sweep resumes where it
stopped; a case whose worker died is recorded with that error.

Workers of an existing cluster (``scheduler="tcp://HOST:8786"``) must import
``uam_experiments``: start them from a shell where ``source env.sh`` was run.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass

from dask.distributed import Client, LocalCluster, as_completed, get_worker
from tqdm import tqdm

from uam_experiments.sweeps.sweep_case import failed_row, run_case
from uam_experiments.sweeps.sweep_file import Case, Sweep
from uam_experiments.sweeps.sweep_table import WORKER_ERROR, append_row, done_keys

__all__ = ["SweepRun", "run_sweep", "TABLE_NAME"]

TABLE_NAME = "cases.csv"


@dataclass
class SweepRun:
    """What one invocation did (the table holds the rows of every invocation)."""

    table: str
    ran: int            # cases run now
    skipped: int        # cases already in the table
    wall_s: float       # s from the first task submitted to the last row written
    workers: int
    scheduler: str

    @property
    def cases_per_s(self) -> float:
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")


def _run_on_worker(case: Case) -> dict:
    try:
        worker = get_worker().name
    except ValueError:          # run in the client's process (tests)
        worker = "local"
    return run_case(case, str(worker))


def _client(scheduler: str | None, workers: int | None):
    """``(client, cluster or None)``."""
    if scheduler:
        return Client(scheduler, timeout="20s"), None
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, host="127.0.0.1",
                           # no fixed port: another cluster may hold 8787
                           dashboard_address=":0", silence_logs=logging.ERROR)
    try:
        return Client(cluster), cluster
    except Exception:
        cluster.close()     # its worker processes with it
        raise


def run_sweep(sweep: Sweep, out_dir: str, *, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True) -> SweepRun:
    """Run every case of ``sweep`` not yet in ``out_dir``'s table.

    Parameters
    ----------
    sweep : Sweep
    out_dir : str
        Directory of the table (created); a table there from the same sweep is resumed.
    scheduler : str, optional
        Address of an existing Dask scheduler; default a local cluster.
    workers : int, optional
        Workers of the local cluster (default: one per core); ignored with ``scheduler``.
    progress : bool
        Show a progress bar (on stderr).
    """
    os.makedirs(out_dir, exist_ok=True)
    table = os.path.join(out_dir, TABLE_NAME)
    done = done_keys(table, sweep.axes, {case.key: case.digest for case in sweep.cases})
    todo = [case for case in sweep.cases if case.key not in done]
    skipped = len(sweep.cases) - len(todo)
    if not todo:
        return SweepRun(table, 0, skipped, 0.0, 0, scheduler or "local")
    client, cluster = _client(scheduler, workers)
    began = time.perf_counter()
    try:
        count = len(client.scheduler_info(n_workers=-1)["workers"])
        futures = {client.submit(_run_on_worker, case, pure=False,
                                 key=f"uam-case-{i}-{time.time_ns()}"): case
                   for i, case in enumerate(todo)}
        with tqdm(total=len(sweep.cases), initial=skipped, disable=not progress,
                  unit="case", desc=sweep.name) as bar:
            for future in as_completed(futures):
                case = futures[future]
                try:
                    row = future.result()
                except Exception as error:  # noqa: BLE001 - e.g. the worker died
                    row = failed_row(case, f"{WORKER_ERROR}: {type(error).__name__}: "
                                           f"{error}", repr(error))
                append_row(table, row, sweep.axes)
                bar.update()
        return SweepRun(table, len(todo), skipped, time.perf_counter() - began, count,
                        scheduler or "local")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
