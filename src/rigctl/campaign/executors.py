"""Where a campaign's jobs run: in this process, on a local process pool, or on a Dask ``distributed`` cluster.

One small interface, :meth:`Executor.run` — a module-level function and a list of items in, ``(index,
result-or-exception)`` out *as each finishes* — so the campaign streams results (progress bar, JSONL written
incrementally) whatever runs them. Why Dask ``distributed`` rather than a home-made network layer: it is the
existing engine for Python task farms (scheduler, workers on other machines, retries, a dashboard), and a
``LocalCluster`` gives the same code path on one machine (``tcp://127.0.0.1`` only, as the tests use it).

A job function must be importable by name on the workers (``rigctl.campaign.campaign.execute``) and its
items picklable; on a remote cluster every worker needs rigctl (and any external controller package)
installed.
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, Protocol

from rigctl.base.errors import ConfigError

EXECUTORS = ("pool", "dask")


class Executor(Protocol):
    name: str

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Yield ``(index, result)`` as jobs finish; a job that raised (or whose worker died) yields the
        exception instead of a result."""
        ...

    def close(self) -> None: ...


class SerialExecutor:
    """In this process, in order (``--jobs 1``: debuggable, and what the tests' monkeypatches see)."""

    name = "serial"

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        for i, item in enumerate(items):
            try:
                yield i, fn(item)
            except Exception as exc:
                yield i, exc

    def close(self) -> None:
        pass


def compiled_stepper_by_default() -> bool:
    """In a campaign worker: use the plant's compiled stepper (``rigctl[fast]``, numba) when numba is installed
    and ``RIGCTL_COMPILED_STEPPER`` does not say otherwise; returns whether it is on.

    Why in workers only: numba's import and the load of its cached kernel cost ~0.45 s CPU once per process,
    and the compiled sub-steps save ~8 µs per simulated ms in the full stack (the same floats:
    ``tests/model/test_compiled_stepper.py``). A worker runs many cells (the anti-skid bench: ~100 per worker,
    1–3 s CPU each), so it pays back within the first few; one ``rigctl run`` of a 15 s manoeuvre would
    lose (``bench/README.md``, "Issue 16: bench workers")."""
    import importlib.util

    from rigctl.model.compiled import ENV_VAR, wanted_by_environment

    if ENV_VAR not in os.environ and importlib.util.find_spec("numba") is not None:
        os.environ[ENV_VAR] = "1"
    return wanted_by_environment()


def _worker_init(nice: int) -> None:
    """Pool workers run niced (a campaign must not starve a shared machine) and die with the campaign's
    process (Linux ``PR_SET_PDEATHSIG``: a killed campaign leaves no orphan computing); Ctrl-C is the
    parent's to handle. They use the compiled plant stepper where numba is installed
    (:func:`compiled_stepper_by_default`)."""
    compiled_stepper_by_default()
    with contextlib.suppress(OSError, AttributeError):
        os.nice(nice)
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class PoolExecutor:
    """A local process pool (the default): one worker per CPU unless told."""

    name = "pool"

    def __init__(self, workers: int | None = None, nice: int = 10) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init, initargs=(nice,))

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        futures: dict[Future[Any], int] = {self.pool.submit(fn, item): i for i, item in enumerate(items)}
        try:
            for fut in as_completed(futures):
                try:
                    yield futures[fut], fut.result()
                except Exception as exc:  # a job that raised, or a worker that died (BrokenProcessPool)
                    yield futures[fut], exc
        except BaseException:
            self._stop()
            raise

    def _stop(self) -> None:
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Dask ``distributed``: the cluster at ``scheduler`` (``tcp://HOST:PORT``), or a ``LocalCluster`` of
    ``workers`` single-threaded worker processes bound to 127.0.0.1 (no dashboard, nothing listens beyond
    this machine)."""

    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None) -> None:
        try:
            import distributed
        except ImportError:
            raise ConfigError(
                "--executor dask needs Dask distributed: pip install 'rigctl[dask]' (dask[distributed])"
            ) from None
        self.cluster: Any = None
        self.scheduler = scheduler
        if scheduler is None:
            import logging

            self.cluster = distributed.LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                protocol="tcp",
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self.client = distributed.Client(self.cluster)
        else:
            try:
                self.client = distributed.Client(scheduler, timeout="30s")
            except (OSError, TimeoutError) as exc:
                raise ConfigError(
                    f"--scheduler {scheduler}: cannot reach the Dask scheduler: {exc}"
                ) from None

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed as dask_completed

        futures = [self.client.submit(fn, item, pure=False) for item in items]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in dask_completed(futures):
                try:
                    yield index[fut.key], fut.result()
                except Exception as exc:
                    yield index[fut.key], exc
        except BaseException:
            self.client.cancel(futures)
            raise

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


def make_executor(
    kind: str = "pool", *, workers: int | None = None, scheduler: str | None = None
) -> Executor:
    """``pool`` (``workers`` ≤ 1: in this process) or ``dask`` (``scheduler`` None: a LocalCluster)."""
    if kind == "pool":
        if scheduler is not None:
            raise ConfigError("--scheduler is for --executor dask")
        n = workers if workers is not None else os.cpu_count() or 1
        return SerialExecutor() if n <= 1 else PoolExecutor(n)
    if kind == "dask":
        if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise ConfigError(f"--scheduler {scheduler!r}: expected tcp://HOST:PORT")
        return DaskExecutor(scheduler, workers)
    raise ConfigError(f"--executor {kind!r}: one of {', '.join(EXECUTORS)}")
