"""The study engine: evaluate many (member, variant) jobs with one function, on Dask distributed or in
this process, and get every result keyed by its job, or an error. Never a partial result.

    with open_engine(scheduler) as engine:        # None: in this process; "local": a LocalCluster;
        results = engine.map(evaluate, context, items)   # "tcp://HOST:PORT": a running scheduler

``items`` is a sequence of ``(Job(member, variant), payload)``; ``evaluate(context, chunk)`` is a
module-level function (Dask workers import it by name) that takes the shared ``context`` and a chunk of
items and returns ``{job: result}`` for exactly the jobs of the chunk. A *variant* is what a job flies
besides its member: a scheme today, a tuner's candidate gains later. The chunks are cut from ``items``
in order, ``chunk_size`` jobs of one variant at a time, whatever the engine, so the in-process engine and
any cluster call ``evaluate`` on the same chunks, and a deterministic ``evaluate`` gives identical results
on both. Results are keyed by job, so the order in which chunks complete does not matter.

On Dask (``DaskEngine``):

* ``context`` is one task whose result every chunk task depends on (each worker fetches it once; unlike
  scattered data, the scheduler can recompute it when the worker holding it dies); each chunk is one task.
* A worker that dies mid-study: the scheduler reruns its tasks on the workers left (a chunk that has
  killed ``distributed.scheduler.allowed-failures`` + 1 workers ends the study with its KilledWorker).
  If no worker is left for ``no_worker_timeout_s``, the study stops with :class:`StudyError`.
* A task that raises ends the study with :class:`StudyError` naming the chunk and the error; the other
  tasks are cancelled and nothing is returned (so nothing partial can be reported as complete).
* An unreachable scheduler is a :class:`StudyError` after ``connect_timeout_s``.

Chunking: a task cost 6-25 ms of scheduling and transfer here, 0.4-1.3 % of one 15 s member's work
(docs/distributions.md, scripts/bench_study.py, measured on a loaded machine), so
:func:`default_chunk_size` puts up to 8 jobs in a task (overhead under 0.2 %) while keeping at least 16
tasks for the workers to share.

Files a context refers to (a ``csv.file`` trajectory) must be readable at the same path on every worker.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

LOCAL = "local"
CONNECT_TIMEOUT_S = 10.0
NO_WORKER_TIMEOUT_S = 30.0
POLL_S = 0.5


class StudyError(RuntimeError):
    """The study could not complete: nothing of it is reported."""


@dataclass(frozen=True, order=True)
class Job:
    member: int
    variant: str


Item = tuple[Job, Any]
Evaluate = Callable[[Any, Sequence[Item]], dict]


def default_chunk_size(n_jobs: int) -> int:
    """Up to 8 jobs per task, and at least 16 tasks when there are that many jobs (see the docstring)."""
    return max(1, min(8, math.ceil(n_jobs / 16)))


def make_chunks(items: Sequence[Item], chunk_size: int | None = None) -> list[tuple[Item, ...]]:
    """Consecutive items, at most ``chunk_size`` per chunk, one variant per chunk; every job once."""
    items = list(items)
    jobs = [job for job, _ in items]
    if len(set(jobs)) != len(jobs):
        raise ValueError("a job appears twice in the study")
    size = default_chunk_size(len(items)) if chunk_size is None else int(chunk_size)
    if size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size!r}")
    chunks: list[list[Item]] = []
    for item in items:
        if chunks and len(chunks[-1]) < size and chunks[-1][-1][0].variant == item[0].variant:
            chunks[-1].append(item)
        else:
            chunks.append([item])
    return [tuple(c) for c in chunks]


def run_chunk(evaluate: Evaluate, context, chunk: Sequence[Item]) -> dict:
    """Evaluate one chunk and check that it answered for exactly its jobs."""
    results = evaluate(context, chunk)
    expected = {job for job, _ in chunk}
    if not isinstance(results, dict) or set(results) != expected:
        got = set(results) if isinstance(results, dict) else type(results).__name__
        raise StudyError(f"{getattr(evaluate, '__name__', evaluate)} returned results for {got!r}, expected "
                         f"exactly the chunk's jobs {sorted(expected)!r}")
    return results


def _identity(value):
    return value


def _describe(chunk: Sequence[Item]) -> str:
    first, last = chunk[0][0], chunk[-1][0]
    return f"members {first.member}..{last.member} of {first.variant}" if len(chunk) > 1 else \
        f"member {first.member} of {first.variant}"


class InProcessEngine:
    """Every chunk in this process, in order (the reference path of the Dask engine)."""

    name = "in-process"

    def map(self, evaluate: Evaluate, context, items: Sequence[Item], chunk_size: int | None = None,
            progress: Callable[[int, int], None] | None = None) -> dict:
        chunks = make_chunks(items, chunk_size)
        results: dict = {}
        for chunk in chunks:
            results.update(run_chunk(evaluate, context, chunk))
            if progress is not None:
                progress(len(results), len(items))
        return results

    def close(self) -> None:
        pass


class DaskEngine:
    """Chunks as tasks on a Dask cluster: a LocalCluster of ``workers`` processes (``scheduler`` "local"),
    or the scheduler at ``scheduler`` (``tcp://HOST:PORT``, started with ``dask scheduler``)."""

    def __init__(self, scheduler: str = LOCAL, workers: int | None = None, *,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S, no_worker_timeout_s: float = NO_WORKER_TIMEOUT_S):
        from distributed import Client, LocalCluster

        self.no_worker_timeout_s = float(no_worker_timeout_s)
        self.cluster = None
        self.name = scheduler
        try:
            if scheduler == LOCAL:
                import os

                self.cluster = LocalCluster(n_workers=workers or min(os.cpu_count() or 1, 4), threads_per_worker=1,
                                            processes=True, dashboard_address=None)
                self.client = Client(self.cluster, timeout=connect_timeout_s)
                self.name = f"LocalCluster ({len(self.cluster.workers)} workers)"
            else:
                self.client = Client(scheduler, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as err:
            self.close()
            raise StudyError(f"cannot reach the Dask scheduler at {scheduler} within {connect_timeout_s:g} s "
                             f"({type(err).__name__}: {err})") from None

    def workers(self) -> int:
        return len(self.client.nthreads())

    def map(self, evaluate: Evaluate, context, items: Sequence[Item], chunk_size: int | None = None,
            progress: Callable[[int, int], None] | None = None) -> dict:
        from distributed import wait

        chunks = make_chunks(items, chunk_size)
        token = f"quad-study-{time.time_ns()}"
        # The context as a task of its own (not scattered data): a worker that dies with it loses nothing
        # the scheduler cannot recompute, and each worker fetches it once.
        shared = self.client.submit(_identity, context, key=f"{token}-context", pure=False)
        futures = {self.client.submit(run_chunk, evaluate, shared, chunk, key=f"{token}-{i}", pure=False): i
                   for i, chunk in enumerate(chunks)}
        pending, results = set(futures), {}
        no_workers_since = None
        try:
            while pending:
                try:
                    done, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    done = set()
                for future in done:
                    i = futures[future]
                    try:
                        results.update(future.result())
                    except Exception as err:  # the task's own error, or KilledWorker, or a lost dependency
                        raise StudyError(f"chunk {i} ({_describe(chunks[i])}) failed: {type(err).__name__}: {err}; "
                                         f"the study is incomplete ({len(results)} of {len(items)} jobs done) and "
                                         "reports nothing") from None
                if progress is not None and done:
                    progress(len(results), len(items))
                if pending and self.workers() == 0:
                    no_workers_since = no_workers_since or time.monotonic()
                    if time.monotonic() - no_workers_since > self.no_worker_timeout_s:
                        raise StudyError(f"no Dask worker left for {self.no_worker_timeout_s:g} s; the study is "
                                         f"incomplete ({len(results)} of {len(items)} jobs done) and reports nothing")
                else:
                    no_workers_since = None
        finally:
            self.client.cancel(list(pending) + [shared])
        return results

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
        if self.cluster is not None:
            self.cluster.close()


@contextmanager
def open_engine(scheduler: str | None = LOCAL, workers: int | None = None, **options):
    """An engine for a study: None (in this process), "local" (a LocalCluster) or a scheduler address."""
    engine = InProcessEngine() if scheduler is None else DaskEngine(scheduler, workers, **options)
    try:
        yield engine
    finally:
        engine.close()


def sleep_probe(context, chunk) -> dict:
    """An evaluation function that does no work but sleep ``context["seconds"]`` per job and return a
    function of the job: for measuring the engine's own cost per task, and for tests of the engine."""
    out = {}
    for job, payload in chunk:
        time.sleep(context.get("seconds", 0.0))
        out[job] = (job.member, job.variant, payload)
    return out
