"""One executor for independent jobs: in-process, one after another, in spawned worker
processes side by side, or through Ray.

    results = run_jobs(fn, [dict(seed=0), dict(seed=1)], executor="ray", workers=2)

calls ``fn(**kwargs)`` once per entry and returns the results in the order of the
entries, with a tqdm bar over finished jobs.  ``fn`` must be a module-level function
(Ray pickles it by name, and each Ray worker imports its module itself) and the kwargs
and results must be picklable.

- ``executor="local"`` (default): the jobs run one after another in this process.
- ``executor="processes"``: ``workers`` (default: all cores) fresh worker processes on this
  machine, started by spawn (never fork: JAX may already run here), take the jobs in order;
  each uses one thread for torch and BLAS, and they share the compilation cache as Ray's do.
  On Linux a worker ends with the process that started it, even when that one is killed.
- ``executor="ray"`` (the optional ``scale`` extra): a local Ray instance with
  ``workers`` CPUs, started on demand and shut down afterwards; or, with ``address``
  (``HOST:PORT`` of a cluster's head, or ``ray://HOST:PORT`` for Ray Client), an
  existing cluster, which must have this package installed.  Ray starts fresh worker
  processes (never forks this one, where JAX may already run).  An address that does not
  answer within ``connect_timeout_s`` raises a ValueError naming it.

Each fresh Ray worker imports the package and compiles the jitted kernels it needs; Ray
workers started here share JAX's persistent compilation cache (``compile_cache_dir``: by
default ``~/.cache/logpush/jax`` for a local instance; ``LOGPUSH_COMPILE_CACHE=off`` or
``compile_cache=False`` turns it off), so that only the first worker ever to need a kernel
compiles it.  ``with ray_session(workers=2): ...`` keeps one Ray instance for several
``run_jobs`` calls.
"""
from __future__ import annotations

import os
import socket
import sys
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Sequence

from tqdm import tqdm

EXECUTORS = ("local", "processes", "ray")
CONNECT_TIMEOUT_S = 5.0
CACHE_VARIABLE = "LOGPUSH_COMPILE_CACHE"  # a directory for JAX's compilation cache in Ray workers, or "off"
CACHE_MAX_BYTES = 2**30  # JAX evicts the least recently used entries beyond this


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
                        help=f"how to run {jobs}: local (one after another, in this process), processes "
                             "(spawned worker processes side by side) or ray")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes, or CPUs of the local Ray instance (all cores)")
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
             connect_timeout_s: float = CONNECT_TIMEOUT_S, compile_cache=None, on_result=None) -> list:
    """``[fn(**job) for job in jobs]`` through ``executor`` (see the module docstring);
    ``workers``: worker processes, or CPUs of a local Ray instance (default: all cores), one
    per job; ``compile_cache``: see ``compile_cache_dir`` (not local); ``on_result(i, result)``, if
    given, is called as each job ``i`` finishes (e.g. to journal it)."""
    executor = check_executor(executor, workers, address)
    jobs = [dict(job) for job in jobs]
    on_result = on_result or (lambda i, result: None)
    with tqdm(total=len(jobs), desc=desc, unit="job", disable=not progress) as bar:
        if executor == "local":
            results = []
            for i, job in enumerate(jobs):
                results.append(fn(**job))
                on_result(i, results[-1])
                bar.update()
            return results
        if executor == "processes":
            return _run_processes(fn, jobs, workers, bar, compile_cache, on_result)
        return _run_ray(fn, jobs, workers, address, connect_timeout_s, bar, compile_cache, on_result)


def _run_processes(fn, jobs, workers, bar, compile_cache, on_result) -> list:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    cache = compile_cache_dir(compile_cache)
    # read by each worker as it starts: one thread each for torch's and BLAS's pools
    variables = {**(cache_env(cache) if cache else {}), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    results = [None] * len(jobs)
    with environment(variables), ProcessPoolExecutor(min(workers or os.cpu_count() or 1, max(len(jobs), 1)),
                                                     mp_context=multiprocessing.get_context("spawn"),
                                                     initializer=end_with_parent, initargs=(os.getpid(),)) as pool:
        index = {pool.submit(fn, **job): i for i, job in enumerate(jobs)}
        try:
            for future in as_completed(index):
                results[index[future]] = future.result()
                on_result(index[future], results[index[future]])
                bar.update()
        except BaseException:  # a job's error (or a dead worker) ends the run: the jobs not started are dropped
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return results


def end_with_parent(parent: int) -> None:
    """A worker's initializer: on Linux the kernel ends the worker (SIGTERM) when the process
    that started it dies, so that a killed run leaves no worker computing on; a worker whose
    parent is already gone exits at once."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # 1: PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os._exit(1)


def _run_ray(fn, jobs, workers, address, connect_timeout_s, bar, compile_cache, on_result) -> list:
    with ray_session(workers, address, compile_cache, connect_timeout_s) as ray:
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        refs = [remote.remote(**job) for job in jobs]
        index = {ref: i for i, ref in enumerate(refs)}
        results, pending = [None] * len(refs), list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                results[index[ref]] = ray.get(ref)
                on_result(index[ref], results[index[ref]])
                bar.update()
        return results


@contextmanager
def ray_session(workers: int | None = None, address: str | None = None, compile_cache=None,
                connect_timeout_s: float = CONNECT_TIMEOUT_S):
    """Ray for one or more ``run_jobs`` calls (yields the ``ray`` module): the instance this
    process already runs, or else one started here (a local instance with ``workers`` CPUs,
    or a connection to the cluster at ``address``) and shut down on exit.  Workers that it
    starts get JAX's persistent compilation cache in ``compile_cache_dir(compile_cache, ...)``."""
    try:
        import ray
    except ImportError as error:
        raise ValueError("executor='ray' needs Ray: pip install 'logpush[scale]'") from error
    if ray.is_initialized():
        yield ray
        return
    cache = compile_cache_dir(compile_cache, local=address is None)
    variables = cache_env(cache) if cache else {}
    if address is not None:
        check_reachable(address, connect_timeout_s)
        where, inherited = dict(address=address, runtime_env={"env_vars": variables} if variables else None), {}
    else:  # a local raylet and its workers inherit the variables (a runtime_env would start extra workers)
        where = dict(num_cpus=workers or os.cpu_count(), include_dashboard=False)
        # Ray runs its workers at nice 15 by default: beside any other work they starve; here
        # they run at this process's priority (unless RAY_worker_niceness says otherwise)
        inherited = {**variables, "RAY_worker_niceness": os.environ.get("RAY_worker_niceness", str(os.nice(0)))}
    with warnings.catch_warnings(), environment(inherited):
        # Ray starts its processes by fork + exec (subprocess), which JAX warns of
        warnings.filterwarnings("ignore", r"os\.fork\(\) was called", RuntimeWarning)
        ray.init(**where, logging_level="ERROR", log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


@contextmanager
def environment(variables: dict):
    """``os.environ`` with ``variables`` set inside the block, restored after it."""
    before = {name: os.environ.get(name) for name in variables}
    os.environ.update(variables)
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def compile_cache_dir(compile_cache=None, local: bool = True) -> str | None:
    """The directory of JAX's persistent compilation cache for worker processes, or None (off):
    ``compile_cache`` (a path; False: off); unset (None), ``$LOGPUSH_COMPILE_CACHE`` (a path,
    or ``off``); unset too, ``<XDG_CACHE_HOME or ~/.cache>/logpush/jax`` for a local instance
    and off for a cluster (whose nodes may not share this path)."""
    if compile_cache is None:
        compile_cache = os.environ.get(CACHE_VARIABLE)
    if compile_cache is None:
        home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        return str(home / "logpush" / "jax") if local else None
    if compile_cache is False or str(compile_cache).strip().lower() in ("", "0", "off", "false", "no"):
        return None
    if not isinstance(compile_cache, (str, os.PathLike)):
        raise ValueError(f"compile_cache must be a directory, False or None, got {compile_cache!r}")
    return str(Path(compile_cache).expanduser().resolve())


def cache_env(directory: str) -> dict:
    """Environment variables that turn on JAX's persistent compilation cache in ``directory``
    for every compile (JAX's default skips compiles under 1 s, which are most of ours), at
    most ``CACHE_MAX_BYTES`` (a size limit also makes JAX lock the folder, so that workers
    never read an entry that another one is writing)."""
    return {"JAX_COMPILATION_CACHE_DIR": directory, "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
            "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0", "JAX_COMPILATION_CACHE_MAX_SIZE": str(CACHE_MAX_BYTES)}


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
