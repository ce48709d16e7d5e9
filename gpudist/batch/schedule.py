"""Where the files of a batch run: in this process, in a process pool, or on Dask workers (a
``LocalCluster`` or an existing scheduler). Each runs :func:`~gpudist.batch.worker.run_file`
per file and hands every row to ``finish`` as it comes."""
import concurrent.futures
import multiprocessing
import os
import threading
import time
from contextlib import contextmanager

from .._optional import optional, require
from .manifest import FAILED, make_row
from .worker import FRAMES_TOPIC, dask_task, run_file

#: how a batch with --jobs > 1 runs when no --cluster or --scheduler is given
CLUSTERS = ("local", "processes")
#: tries at connecting to an existing scheduler: distributed's Client asserts that the
#: scheduler's first batch of messages holds only "stream-start", and a message for every
#: client sent within the same 2 ms (seen while a worker of the cluster was being restarted)
#: fails that assertion; a second connection does not meet it
CONNECT_TRIES = 3


def worker_env(jobs):
    """Environment of each of ``jobs`` workers on this machine: PoCL's threads shared out
    (the cores divided by the workers), so that they do not fight over the cores."""
    threads = str(max(1, (os.cpu_count() or 1) // max(1, jobs)))
    return {"POCL_CPU_MAX_CU_NUM": threads, "POCL_MAX_PTHREAD_COUNT": threads}


def _set_env(env):
    os.environ.update(env)


def default_cluster(jobs):
    """``None`` (this process) for one job; for more, a ``LocalCluster`` when Dask's
    distributed is installed (a lost worker's file is retried), else a process pool."""
    if jobs <= 1:
        return None
    return "local" if optional("distributed") is not None else "processes"


@contextmanager
def open_client(jobs=1, scheduler=None, cluster=None, threads=2):
    """The ``client`` :func:`gpudist.batch.undistort_files` takes: None, a Dask Client (of
    ``scheduler``'s cluster, or of a LocalCluster of ``jobs`` workers of ``threads`` threads)
    or a process pool of ``jobs`` processes (one file at a time each); closed on leaving."""
    if scheduler is not None and cluster is not None:
        raise ValueError(f"expected a scheduler or a cluster, got both ({scheduler!r}, "
                         f"{cluster!r})")
    if cluster is not None and cluster not in CLUSTERS:
        raise ValueError(f"cluster: expected one of {', '.join(CLUSTERS)}, got {cluster!r}")
    kind = "scheduler" if scheduler is not None else cluster or default_cluster(jobs)
    if kind is None:
        yield None
    elif kind == "processes":
        with concurrent.futures.ProcessPoolExecutor(
                jobs, mp_context=multiprocessing.get_context("spawn"),
                initializer=_set_env, initargs=(worker_env(jobs),)) as pool:
            yield pool
    else:
        distributed = require("distributed", "a batch on Dask")
        if kind == "scheduler":
            with _connect(distributed, scheduler) as client:
                yield client
            return
        import dask
        # the workers' statistical profiler (a stack sample every 10 ms) halved the files/s
        # of a batch of small photos (bench/bench_batch.py): off
        with dask.config.set({"distributed.worker.profile.enabled": False}), \
                distributed.LocalCluster(n_workers=jobs, threads_per_worker=threads,
                                         processes=True, dashboard_address=None,
                                         env=worker_env(jobs)) as lc, \
                distributed.Client(lc) as client:
            yield client


def _connect(distributed, scheduler, tries=CONNECT_TRIES):
    """A Client of ``scheduler``, retried up to ``tries`` times where distributed's handshake
    asserts (CONNECT_TRIES); any other error, or the last try's, is raised."""
    for attempt in range(tries):
        try:
            return distributed.Client(scheduler)
        except AssertionError:
            if attempt == tries - 1:
                raise
            time.sleep(0.1 * (attempt + 1))


def _task_error(src, dst, exc):
    """The row of a file whose task ended without a row (its worker lost, too often)."""
    name = type(exc).__name__
    if name in ("KilledWorker", "BrokenProcessPool"):
        return make_row(src, dst, FAILED, error=f"{name}: the worker running this file was "
                        f"lost ({exc})")
    return make_row(src, dst, FAILED, error=f"{name}: {exc}")


def run_here(tasks, model, options, finish, progress, threads=1):
    """In this process, ``threads`` files at once (one is read and encoded while the device
    resamples another). On an interrupt the files in flight stop (a video at its next frame,
    leaving nothing), the rows of those that ended are recorded, and it is raised again."""
    stop = threading.Event()

    def one(src, dst):
        def report(done):
            if stop.is_set():
                raise KeyboardInterrupt
            progress.frames(str(src), done)
        return run_file(src, dst, model, options, report=report)

    recorded = set()
    with concurrent.futures.ThreadPoolExecutor(max(1, threads)) as ex:
        futures = {ex.submit(one, src, dst): i for i, src, dst in tasks}
        try:
            for f in concurrent.futures.as_completed(futures):
                finish(futures[f], f.result())
                recorded.add(f)
        except BaseException:
            stop.set()
            for f in futures:
                f.cancel()
            for f in futures:
                if f not in recorded and not f.cancelled() and f.exception() is None:
                    finish(futures[f], f.result())
            raise


def run_pool(pool, tasks, model, options, finish):
    """On a concurrent.futures executor: a lost process fails the files it had (no retry)."""
    futures = {pool.submit(run_file, os.path.abspath(src), os.path.abspath(dst), model,
                           options): (i, src, dst)
               for i, src, dst in tasks}
    try:
        for f in concurrent.futures.as_completed(futures):
            i, src, dst = futures[f]
            try:
                row = f.result()
            except concurrent.futures.process.BrokenProcessPool as exc:
                row = _task_error(src, dst, exc)
            finish(i, row)
    finally:
        for f in futures:
            f.cancel()


def run_dask(client, tasks, model, options, finish, progress):
    """On Dask: one task per file; a worker lost mid-file makes the scheduler run the file
    again elsewhere (up to its ``allowed-failures``, then the row says so)."""
    import uuid

    from distributed import as_completed
    client.subscribe_topic(FRAMES_TOPIC, lambda event: progress.frames(*event[1]))
    run_id = uuid.uuid4().hex[:8]
    planned_ns = time.time_ns()         # every output path was free before this (the plan)
    futures = {}
    for i, src, dst in tasks:
        key = f"gpudist-undistort-{run_id}-{i}"
        futures[client.submit(dask_task, os.path.abspath(src), os.path.abspath(dst), model,
                              options, str(src), planned_ns, key=key,
                              pure=False)] = (i, src, dst)
    try:
        for f in as_completed(futures):
            i, src, dst = futures[f]
            row = f.result() if f.status == "finished" else _task_error(src, dst, f.exception())
            finish(i, row)
            f.release()
    finally:
        client.unsubscribe_topic(FRAMES_TOPIC)
        client.cancel([f for f in futures if f.status == "pending"])
