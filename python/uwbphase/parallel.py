"""Spreading independent jobs over local processes or a Dask cluster, results in job order.

Every job uwbphase spreads (a tracking run of one recording with one configuration and one seed,
a tuning trial, a scene simulation) is a pure function of its arguments, so a serial run, a
process pool and a Dask cluster give identical results for the same seeds.

Local processes use the "spawn" start method: no fork of a process that may hold Rust or HDF5
threads. On a Dask cluster (``scheduler="tcp://host:port"``) the workers need uwbphase installed
and recordings given by path need a file system the workers share.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any

from .errors import InputError

ProgressFn = Callable[[int, int], None]


def _call_with_setup(item: Any, fn: Callable[[Any], Any], setup: tuple | None, token: str) -> Any:
    """Run the ``(initializer, initargs)`` of ``setup`` once per Dask worker process and
    ``map_jobs`` call (``token``), then ``fn(item)``."""
    if setup is not None and _WORKER_SETUP.get("token") != token:
        initializer, initargs = setup
        initializer(*initargs)
        _WORKER_SETUP["token"] = token
    return fn(item)


_WORKER_SETUP: dict[str, Any] = {}


def _map_dask(fn, items, scheduler: str, progress, initializer, initargs) -> list[Any]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise InputError(
            f"{scheduler}: a Dask scheduler needs `pip install 'uwbphase[dask]'`"
        ) from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise InputError(f"{scheduler}: cannot reach the Dask scheduler ({exc})") from None
    total = len(items)
    out: list[Any] = [None] * total
    with client:
        # the setup travels once to every worker, not once per job
        setup = (
            client.scatter((initializer, initargs), broadcast=True)
            if initializer is not None
            else None
        )
        futures = client.map(
            _call_with_setup, items, fn=fn, setup=setup, token=uuid.uuid4().hex, pure=False
        )
        index = {f.key: k for k, f in enumerate(futures)}
        for done, fut in enumerate(dask_completed(futures), start=1):
            out[index[fut.key]] = fut.result()
            if progress:
                progress(done, total)
    return out


def map_jobs(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: ProgressFn | None = None,
    initializer: Callable[..., None] | None = None,
    initargs: tuple[Any, ...] = (),
) -> list[Any]:
    """``[fn(x) for x in items]`` in the order of ``items``.

    ``scheduler`` given: on that Dask cluster. Otherwise a local process pool of ``workers``
    processes (default: all cores; ``workers=1`` runs serially in this process).
    ``initializer(*initargs)`` runs once per worker before its first job; ``progress(done,
    total)`` after every finished job.
    """
    items = list(items)
    total = len(items)
    if progress:
        progress(0, total)
    if scheduler:
        return _map_dask(fn, items, scheduler, progress, initializer, initargs)
    n_workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if n_workers < 1:
        raise InputError(f"workers must be >= 1, got {workers}")
    n_workers = max(1, min(n_workers, total))
    out: list[Any] = [None] * total
    if n_workers == 1:
        if initializer is not None:
            initializer(*initargs)
        for k, item in enumerate(items):
            out[k] = fn(item)
            if progress:
                progress(k + 1, total)
        return out
    with ProcessPoolExecutor(
        max_workers=n_workers,
        mp_context=get_context("spawn"),
        initializer=initializer,
        initargs=initargs,
    ) as pool:
        futures = {pool.submit(fn, item): k for k, item in enumerate(items)}
        try:
            for done, fut in enumerate(as_completed(futures), start=1):
                out[futures[fut]] = fut.result()
                if progress:
                    progress(done, total)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return out


__all__ = ["map_jobs"]
