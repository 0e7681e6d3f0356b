"""Progress of the computations that can take minutes (designs, certificates, radii): a text bar on
standard error that appears only once the work has run for :data:`DELAY` seconds, so the common
sub-second call prints nothing, and a long one says what it is solving and how many solves it has
done (a bisection's total is not known in advance).

One bar per thread, opened by the outermost public call (:func:`long_running`); the calls it makes
add to it. A run with its own bar (the reproduction, a sweep, an experiment) mutes these with
:func:`quiet`. By default a bar is drawn only on a terminal: a log, a pipe or a notebook's stored
output would keep every redraw (``set_progress(True)`` draws it there too). Plain ``tqdm.std``:
``tqdm.auto`` warns in a Jupyter kernel without ipywidgets.
"""

from __future__ import annotations

import functools
import sys
import threading
from contextlib import contextmanager
from typing import Any, Callable, Iterator, TypeVar

__all__ = ["DELAY", "long_running", "quiet", "set_progress", "starting", "task"]

#: seconds of work before a bar is shown
DELAY = 3.0
_SETTINGS: dict[str, bool | None] = {"enabled": None}     # None: on a terminal only
_local = threading.local()
_MUTED = object()

F = TypeVar("F", bound=Callable[..., Any])


def set_progress(enabled: bool | None) -> bool | None:
    """Show the progress of designs and certificates that run past 3 s: always (True), never (False),
    or, the default (None), when standard error is a terminal (not in a log, a pipe or a notebook,
    whose stored output would keep every redraw); returns the previous setting."""
    if enabled is not None and not isinstance(enabled, bool):
        raise TypeError(f"enabled: expected True, False or None, got {enabled!r}")
    old = _SETTINGS["enabled"]
    _SETTINGS["enabled"] = enabled
    return old


def _shown() -> bool:
    enabled = _SETTINGS["enabled"]
    if enabled is None:
        isatty = getattr(sys.stderr, "isatty", None)
        return bool(isatty is not None and isatty())
    return enabled


@contextmanager
def task(name: str) -> Iterator[None]:
    """The bar of the computation ``name``, unless one is open in this thread (or muted)."""
    if getattr(_local, "bar", None) is not None or not _shown():
        yield
        return
    from tqdm.std import tqdm

    bar = tqdm(desc=name, delay=DELAY, leave=False, file=sys.stderr, dynamic_ncols=True,
               bar_format="{desc}: {n} solves [{elapsed}{postfix}]")
    # the bar is drawn when it is updated; one solve can last a minute, so a ticker redraws the time
    done = threading.Event()
    ticker = threading.Thread(target=_tick, args=(bar, done), name="ilc-progress", daemon=True)
    ticker.start()
    _local.bar = bar
    try:
        yield
    finally:
        _local.bar = None
        done.set()
        ticker.join()
        bar.close()


def _tick(bar: Any, done: threading.Event) -> None:
    if done.wait(DELAY):
        return
    while not done.wait(1.0):
        bar.refresh()


@contextmanager
def quiet() -> Iterator[None]:
    """No bar from the calls inside (a run that shows its own)."""
    before = getattr(_local, "bar", None)
    _local.bar = _MUTED
    try:
        yield
    finally:
        _local.bar = before


def starting(what: str) -> None:
    """A solve starts: the bar (if one is open) says what, and counts it."""
    bar = getattr(_local, "bar", None)
    if bar is None or bar is _MUTED:
        return
    bar.set_postfix_str(what, refresh=False)
    bar.update(1)


def long_running(name: str) -> Callable[[F], F]:
    """Decorate a public function whose work may take more than a few seconds with a :func:`task`."""
    def wrap(fn: F) -> F:
        @functools.wraps(fn)
        def inner(*args: Any, **kwargs: Any) -> Any:
            with task(name):
                return fn(*args, **kwargs)
        return inner  # type: ignore[return-value]
    return wrap
