"""Running a sweep: serially, on the standard library's process pool, or on a dask cluster.

No scheduler of our own: the pool's or dask's queue holds the points; results come back as they
finish, and each is written to the store before the next is taken, so an interrupted sweep keeps
every point that finished and a rerun computes only the others.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import warnings
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

from .._workers import pool_initializer
from .._validation import as_int
from .point import evaluate
from .result import SweepResult
from .store import Store

if TYPE_CHECKING:       # for the annotations only: grid.Sweep.run imports this module (no import cycle)
    from .grid import Point, Sweep

__all__ = ["run_sweep"]


def _serial(sweep: Sweep, todo: list[Point]) -> Iterator[dict]:
    for p in todo:
        yield evaluate(sweep.factory, p, sweep.settings)


#: a pool whose worker died (killed, out of memory, a factory that exits the process) is started again
#: for the points not yet finished, at most this often; the points finished are never computed again
POOL_RESTARTS = 2


def _pool(sweep: Sweep, todo: list[Point], workers: int) -> Iterator[dict]:
    # "spawn": a clean interpreter per worker on every platform (a forked copy of a process that holds
    # threads, numba's or BLAS's, can deadlock)
    ctx = multiprocessing.get_context("spawn")
    remaining = {p.index: p for p in todo}
    for attempt in range(POOL_RESTARTS + 1):
        try:
            # one BLAS thread per worker, and workers that exit with this process (ilc_control._workers)
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=pool_initializer) as pool:
                futures = {pool.submit(evaluate, sweep.factory, p, sweep.settings): p.index
                           for p in remaining.values()}
                try:
                    for fut in as_completed(futures):
                        record = fut.result()
                        remaining.pop(futures[fut], None)
                        yield record
                finally:
                    for fut in futures:
                        fut.cancel()
            return
        except BrokenProcessPool as exc:
            # a dead worker takes every point in flight with it, not only its own: the others go again
            if attempt == POOL_RESTARTS:
                raise RuntimeError(
                    f"a worker process died {attempt + 1} times (killed, out of memory, or the factory ended the"
                    f" process); {len(remaining)} point(s) not computed: {sorted(remaining)[:10]}. The points"
                    " finished are in the store; run again to compute the rest, or workers=1 to see the"
                    " failure in this process") from exc
            warnings.warn(f"a worker process died (killed, out of memory, or the factory ended the process):"
                          f" a new pool computes the {len(remaining)} point(s) not finished", RuntimeWarning,
                          stacklevel=2)


_GUARD = ('if __name__ == "__main__":\n    res = sweep.run(...)\n(a process pool starts fresh interpreters that'
          ' import your script again; unguarded, each would start the sweep once more)')


def _unguarded_script_line() -> int | None:
    """The line of this process's main script that called into the sweep from its top level, outside an
    ``if __name__ == "__main__":`` block, or None (called from a function, a notebook, or guarded)."""
    import ast

    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if main is None or not path or not os.path.isfile(path):
        return None
    frame: Any = sys._getframe(1)
    while frame is not None and frame.f_globals is not vars(main):
        frame = frame.f_back
    if frame is None or frame.f_code.co_name != "<module>":
        return None
    line = frame.f_lineno
    try:
        tree = ast.parse(open(path, encoding="utf-8").read())
    except (OSError, SyntaxError, UnicodeDecodeError):
        return None
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test) and "__name__" in ast.unparse(node.test):
            if node.lineno <= line <= (node.end_lineno or node.lineno):
                return None
    return line


def _factory_unimportable(sweep: Sweep) -> bool:
    """The factory is defined in a script read from stdin or ``-c``: a worker process cannot import it."""
    main = sys.modules.get("__main__")
    factory_module = getattr(sweep.factory, "__module__", None) or getattr(getattr(sweep.factory, "func", None),
                                                                          "__module__", None)
    path = getattr(main, "__file__", None)
    return factory_module == "__main__" and not (path and os.path.isfile(path))


def _dask(sweep: Sweep, todo: list[Point], client: Any) -> Iterator[dict]:
    from distributed import as_completed as dask_completed

    # pure=False: dask must not reuse one point's result for another; retries are dask's
    futures = client.map(evaluate, [sweep.factory] * len(todo), todo, [sweep.settings] * len(todo),
                         pure=False, retries=1, key=[f"ilc-point-{sweep.spec_hash()}-{p.index}" for p in todo])
    try:
        for fut in dask_completed(futures):
            yield fut.result()
    finally:
        client.cancel(futures)


def run_sweep(sweep: Sweep, *, client: Any = None, workers: int | None = None, store: Any = None,
              progress: bool = True) -> SweepResult:
    """Evaluate every point of ``sweep`` that ``store`` does not hold yet.

    Parameters
    ----------
    client : distributed.Client, optional
        Run the points on this dask cluster (``pip install ilc-control[distributed]``).
    workers : int, optional
        Without a client: 1 runs serially in this process; more (default: the number of CPUs) on a
        local process pool.
    store : str or path, optional
        A ``.jsonl`` file; every finished point is written to it at once, and a rerun with the same
        sweep and store computes only the points it lacks.
    progress : bool
        A progress bar (tqdm) of the points.

    Returns
    -------
    SweepResult
    """
    if client is not None and workers is not None:
        raise ValueError("workers: only without a client (the cluster has its own workers)")
    if client is not None and not all(callable(getattr(client, name, None)) for name in ("map", "cancel")):
        # before the store is made: client="nonsense" ended in "'str' object has no attribute 'map'" after it
        raise TypeError(f"client: expected a distributed.Client, got {type(client).__name__} {client!r}")
    workers = (os.cpu_count() or 1) if workers is None else as_int("workers", workers, minimum=1)
    if not isinstance(progress, bool):
        raise TypeError(f"progress: expected True or False, got {progress!r}")
    if store is None:
        return _run(sweep, None, client, workers, progress)
    with Store(store, sweep.spec(), sweep.spec_hash(), {p.index: p.identity for p in sweep.points}) as st:
        return _run(sweep, st, client, workers, progress)


def _run(sweep: Sweep, st: Store | None, client: Any, workers: int, progress: bool) -> SweepResult:
    records: dict[int, dict] = {} if st is None else {i: r for i, r in st.records.items() if i < len(sweep)}
    todo = [p for p in sweep.points if p.index not in records]
    if client is not None:
        stream = _dask(sweep, todo, client)
    elif workers == 1 or len(todo) <= 1:
        stream = _serial(sweep, todo)
    else:
        line = _unguarded_script_line()
        if line is not None:
            raise RuntimeError(f"Sweep.run on a process pool was called at the top level of the script"
                               f" {sys.modules['__main__'].__file__} (line {line}): put it"
                               f" under\n{_GUARD}; or run serially with workers=1")
        if _factory_unimportable(sweep):
            warnings.warn("Sweep.run: the factory is defined in a script read from standard input (or -c), which"
                          " a worker process cannot import; running the points serially in this process",
                          RuntimeWarning, stacklevel=4)
            stream = _serial(sweep, todo)
        else:
            stream = _pool(sweep, todo, min(workers, len(todo)))
    bar = None
    if progress and todo:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(sweep), initial=len(records), desc="sweep", unit="point")
    try:
        for rec in stream:
            if st is not None:
                st.add(rec)
            records[rec["index"]] = rec
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    return SweepResult(sweep, [records[i] for i in sorted(records)])
