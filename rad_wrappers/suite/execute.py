"""Runs the bench's cells: serially, in worker processes (``--workers N``) or as Ray tasks (``--ray``).

Every way runs the same :func:`~rad_wrappers.suite.cells.run_cell` on the same payloads, and a
cell starts only when the cells it depends on have finished (train → adversary → eval; the
conservatism trick after its DQN and RAD-DRN). Worker processes are spawned (no forked torch or
Ray state) and pin torch to one thread; so does every cell, so the numbers are the same.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
from collections.abc import Callable
from typing import Any

from rad_wrappers.error import InternalError, InvalidArgumentError
from rad_wrappers.suite.cells import run_cell

__all__ = ["execute", "RAY_HINT"]

#: How to get Ray when ``--ray`` is given without it.
RAY_HINT = "pip install 'rad-wrappers[ray]'"

OnDone = Callable[[dict[str, Any], dict[str, Any]], None]


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)
    _exit_with_parent()


def _exit_with_parent(period: float = 1.0) -> None:
    """Ends this worker process within ``period`` seconds of the bench process that spawned it ending.

    A bench killed by a signal it does not handle (``SIGTERM`` from a scheduler, ``SIGKILL``) runs no
    clean-up, and spawned workers would otherwise keep training their cells, beside a resumed bench
    that trains the same cells into the same folders. The cells resume from their checkpoints.
    """
    import os
    import threading
    import time

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(period)
        os._exit(1)

    threading.Thread(target=watch, name="rad-bench-parent-watch", daemon=True).start()


def _serial(payloads: list[dict[str, Any]], on_done: OnDone) -> None:
    for p in payloads:
        on_done(p, run_cell(p))


def _schedule(payloads: list[dict[str, Any]], submit: Callable[[dict[str, Any]], Any], wait: Callable[[list[Any]], tuple[list[Any], list[Any]]],
              result: Callable[[Any], dict[str, Any]], on_done: OnDone) -> None:  # fmt: skip
    """Submits each payload once its dependencies are finished; ``wait`` returns ``(done, still_running)`` handles."""
    ids = {p["id"] for p in payloads}
    finished: set[str] = set()
    pending = list(payloads)
    running: dict[Any, dict[str, Any]] = {}
    while pending or running:
        ready = [p for p in pending if all(d not in ids or d in finished for d in p["dep_ids"])]
        for p in ready:
            pending.remove(p)
            running[submit(p)] = p
        if not running:
            raise InternalError(f"bench cells wait on each other: {[p['id'] for p in pending]}")
        done, _ = wait(list(running))
        for handle in done:
            p = running.pop(handle)
            on_done(p, result(handle))
            finished.add(p["id"])


def _processes(payloads: list[dict[str, Any]], workers: int, on_done: OnDone) -> None:
    ctx = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker)
    try:
        _schedule(
            payloads,
            submit=lambda p: pool.submit(run_cell, p),
            wait=lambda fs: tuple(map(list, cf.wait(fs, return_when=cf.FIRST_COMPLETED))),  # type: ignore[arg-type, return-value]
            result=lambda f: f.result(),
            on_done=on_done,
        )
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InvalidArgumentError(f"--ray needs the `ray` package, which is not installed: {RAY_HINT}", "ray") from None
    return ray


def _ray(payloads: list[dict[str, Any]], address: str, on_done: OnDone) -> None:
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        try:
            if address == "local":
                ray.init(log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
        except (ConnectionError, ValueError, RuntimeError) as err:
            raise InvalidArgumentError(
                f"--ray {address}: cannot connect ({type(err).__name__}: {err}); pass the address of a running cluster "
                "(`ray start --head` prints it) or 'local'",
                "ray",
            ) from None
        started = True
    task = ray.remote(num_cpus=1)(run_cell)

    def wait(refs: list[Any]) -> tuple[list[Any], list[Any]]:
        done, rest = ray.wait(refs, num_returns=1)
        return list(done), list(rest)

    try:
        _schedule(payloads, submit=lambda p: task.remote(p), wait=wait, result=lambda r: ray.get(r), on_done=on_done)
    finally:
        if started:
            ray.shutdown()


def execute(payloads: list[dict[str, Any]], on_done: OnDone, workers: int = 1, ray: str | None = None) -> None:
    """Runs ``payloads`` (each with ``"dep_ids"``, the ids of the cells it needs) and calls ``on_done(payload, result)``
    in the order they finish. ``ray`` wins over ``workers``; ``workers == 1`` runs them here, in order."""
    if ray is not None:
        _ray(payloads, ray, on_done)
    elif workers > 1:
        _processes(payloads, workers, on_done)
    else:
        _serial(payloads, on_done)
