"""What every worker process the package starts does first (the sweeps' and the reproduction's pools).

* One BLAS thread (:mod:`ilc_control._blas`): the workers already fill the cores.
* It exits when the process that started it does. A worker of a ``ProcessPoolExecutor`` waits for
  work on a queue and outlives a driver killed with SIGKILL (measured: after ``kill -9`` of a sweep,
  its workers stayed alive, holding memory and a core each). A daemon thread joins the parent's
  sentinel (``multiprocessing.parent_process()``, any start method and platform) and ends the worker
  when it fires.
"""

from __future__ import annotations

import os
import threading

from ._blas import single_blas_thread

__all__ = ["pool_initializer"]


def _exit_with_parent() -> None:
    import multiprocessing

    parent = multiprocessing.parent_process()
    if parent is None:          # not a child of a multiprocessing parent: nothing to watch
        return
    parent.join()               # returns when the parent has exited, however it ended
    os._exit(1)


def pool_initializer() -> None:
    """A pool's initializer: one BLAS thread, no progress bars (the parent shows its own), and exit
    with the parent."""
    from ._progress import set_progress

    single_blas_thread()
    set_progress(False)
    threading.Thread(target=_exit_with_parent, name="ilc-exit-with-parent", daemon=True).start()
