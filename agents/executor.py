"""One executor for independent jobs: in-process, one after another, or through Ray.

    results = run_jobs(fn, [dict(seed=0), dict(seed=1)], executor="ray", workers=2)

calls ``fn(**kwargs)`` once per entry and returns the results in the order of the
entries, with a tqdm bar over finished jobs.  ``fn`` must be a module-level function
(Ray pickles it by name, and each Ray worker imports its module itself) and the kwargs
and results must be picklable.

- ``executor="local"`` (default): the jobs run one after another in this process.
- ``executor="ray"`` (the optional ``scale`` extra): a local Ray instance with
  ``workers`` CPUs, started on demand and shut down afterwards; or, with ``address``
  (``HOST:PORT`` of a cluster's head, or ``ray://HOST:PORT`` for Ray Client), an
  existing cluster, which must have this package installed.  Ray starts fresh worker
  processes (never forks this one, where JAX may already run).  An address that does not
  answer within ``connect_timeout_s`` raises a ValueError naming it.
"""
from __future__ import annotations

import os
import socket
from typing import Callable, Sequence

from tqdm import tqdm

EXECUTORS = ("local", "ray")
CONNECT_TIMEOUT_S = 5.0


def check_executor(executor: str, workers=None, address=None) -> str:
    """``executor`` lower-cased, after checking ``workers`` (an integer >= 1 or None) and
    ``address`` (only with Ray); a ValueError names a bad value."""
    name = str(executor).lower()
    if name not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose one of {list(EXECUTORS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if address is not None and name != "ray":
        raise ValueError(f"an address ({address!r}) needs executor='ray', got executor={executor!r}")
    return name


def add_executor_arguments(parser, jobs: str = "the jobs", tasks_per_job: bool = False) -> None:
    """``--executor``, ``--workers`` and ``--address`` on an argparse parser (pass them on to
    ``run_jobs``), and with ``tasks_per_job`` ``--tasks-per-job`` (pass it on to ``chunks``)."""
    parser.add_argument("--executor", default="local", choices=EXECUTORS,
                        help=f"how to run {jobs}: local (one after another, in this process) or ray")
    parser.add_argument("--workers", type=int, default=None, help="CPUs of the local Ray instance (all cores)")
    parser.add_argument("--address", default=None, help="an existing Ray cluster: HOST:PORT or ray://HOST:PORT")
    if tasks_per_job:
        parser.add_argument("--tasks-per-job", type=int, default=None,
                            help="tasks per job (default: all tasks of a setting in one job)")


def chunks(items, size: int | None = None) -> list[list]:
    """``items`` cut into consecutive lists of ``size`` (the last one shorter; None: one list
    of all); a ValueError names a size that is not an integer >= 1."""
    items = list(items)
    if size is None:
        return [items] if items else []
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        raise ValueError(f"tasks per job must be an integer >= 1, got {size!r}")
    return [items[i:i + size] for i in range(0, len(items), size)]


def run_jobs(fn: Callable, jobs: Sequence[dict], executor: str = "local", workers: int | None = None,
             address: str | None = None, progress: bool = True, desc: str = "jobs",
             connect_timeout_s: float = CONNECT_TIMEOUT_S) -> list:
    """``[fn(**job) for job in jobs]`` through ``executor`` (see the module docstring);
    ``workers``: CPUs of a local Ray instance (default: all cores), one per job."""
    executor = check_executor(executor, workers, address)
    jobs = [dict(job) for job in jobs]
    with tqdm(total=len(jobs), desc=desc, unit="job", disable=not progress) as bar:
        if executor == "local":
            results = []
            for job in jobs:
                results.append(fn(**job))
                bar.update()
            return results
        return _run_ray(fn, jobs, workers, address, connect_timeout_s, bar)


def _run_ray(fn, jobs, workers, address, connect_timeout_s, bar) -> list:
    try:
        import ray
    except ImportError as error:
        raise ValueError("executor='ray' needs Ray: pip install 'logpush[scale]'") from error
    started = not ray.is_initialized()
    if started:
        if address is not None:
            check_reachable(address, connect_timeout_s)
            ray.init(address=address, logging_level="ERROR", log_to_driver=False)
        else:
            ray.init(num_cpus=workers or os.cpu_count(), include_dashboard=False, logging_level="ERROR",
                     log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        refs = [remote.remote(**job) for job in jobs]
        index = {ref: i for i, ref in enumerate(refs)}
        results, pending = [None] * len(refs), list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                results[index[ref]] = ray.get(ref)
                bar.update()
        return results
    finally:
        if started:
            ray.shutdown()


def check_reachable(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """A ValueError naming ``address`` (``[ray://]HOST:PORT``) unless a TCP connection to it
    opens within ``timeout_s`` seconds."""
    host, sep, port = str(address).removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"a Ray address must look like HOST:PORT or ray://HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as error:
        raise ValueError(f"no Ray cluster answers at {address!r} within {timeout_s:g} s ({error})") from None
