"""Sweep jobs as Ray tasks: the sweep of :mod:`megapick.eval.sweep` on a Ray cluster, or on a local Ray instance.

Each job is one task (one CPU) running :func:`megapick.eval.sweep.execute_job`, the function the local pool
runs, so a job gives the same rows on either backend; the rows come back to this process, which appends them
to ``results.csv`` as each task finishes (resume and crash rows work as with the local pool). A task whose
worker process dies is retried once by Ray, then recorded as crashed ("the worker process died"). Ctrl-C
cancels the tasks still running; they run again on resume.

Without an address a local Ray instance is started with ``workers`` CPUs (so at most ``workers`` jobs run at
once), its workers at normal priority (Ray's default niceness of 15 starves them beside any other load: a
one-block run took 65 s instead of 7 s on a 2-core machine), and stopped at the end; the current folder is
put on the workers' ``PYTHONPATH`` so that a job runner named ``module:function`` is found as in this
process. With an address (``ray://head:10001`` or ``head:6379``) the jobs run on that cluster, as many at once
as it has CPUs, at the priority the cluster gives its workers: every node needs megapick installed (the same
version) and must see the scenario files and the output folder under the same paths (a shared filesystem),
since each job reads its scenario and writes its run folder where it runs.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from typing import Any

from megapick.errors import MegapickError
from megapick.eval.sweep import Job, JobResult, JobStatus, crash_rows, execute_job

log = logging.getLogger(__name__)

#: Object store of a local Ray instance (bytes): jobs send small rows, not arrays.
LOCAL_OBJECT_STORE = 256 * 1024 * 1024


def _crashed(job: Job, reason: str) -> JobResult:
    return JobResult(job, JobStatus.CRASHED, tuple(crash_rows(job, reason)), reason)


def run_on_ray(
    jobs: Sequence[Job],
    spec: str | Callable[[Job], Any],
    record: Callable[[JobResult], None],
    *,
    workers: int,
    address: str | None = None,
) -> None:
    """Run ``jobs`` as Ray tasks and ``record`` each result as it finishes (see the module's notes).

    Raises:
        MegapickError: Ray is not installed, or the cluster at ``address`` cannot be reached.
        KeyboardInterrupt: Ctrl-C, or a job interrupted; the unfinished tasks are cancelled.
    """
    try:
        import ray
        from ray.exceptions import RayError, WorkerCrashedError
    except ImportError as exc:  # a third-party extra, not part of the base install
        raise MegapickError(f"the Ray backend needs Ray: pip install 'megapick[ray]' ({exc})") from exc
    if not jobs:
        return
    started = not ray.is_initialized()
    if started:
        common: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
        try:
            if address is not None:
                ray.init(address=address, **common)
            else:
                path = os.pathsep.join(p for p in (os.getcwd(), os.environ.get("PYTHONPATH", "")) if p)
                ray.init(
                    num_cpus=workers,
                    object_store_memory=LOCAL_OBJECT_STORE,
                    runtime_env={"env_vars": {"PYTHONPATH": path}},
                    # Ray runs its workers at niceness 15 by default: beside any other load they would starve
                    _system_config={"worker_niceness": 0},
                    **common,
                )
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"the Ray cluster at {address!r}" if address is not None else "a local Ray instance"
            raise MegapickError(f"cannot start the sweep on {where}: {exc}") from exc
    task = ray.remote(num_cpus=1, max_retries=1)(execute_job)
    refs = {task.remote(job, spec): job for job in jobs}
    pending = list(refs)
    log.info("ray: %d tasks submitted (%s)", len(refs), address or f"local, {workers} CPUs")
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                job = refs[ref]
                try:
                    res = ray.get(ref)
                except WorkerCrashedError:
                    res = _crashed(job, "the worker process died")
                except RayError as exc:  # the task could not run: its worker failed to start or to import
                    res = _crashed(job, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
                if res.status is JobStatus.INTERRUPTED:
                    raise KeyboardInterrupt
                record(res)
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
