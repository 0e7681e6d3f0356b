"""A per-sample watchdog for a rig: every ``reset()`` and ``step(u)`` of the plant must answer in time.

The plant's calls run in one worker thread; the experiment waits for each answer at most
``timeout`` seconds. A call that does not answer in time is a :class:`TimeoutError` (the experiment
aborts the trial, keeps the completed ones, and the next ``run`` repeats it). A Python thread cannot be
killed, so the late call is left to finish on its own (the worker is a daemon: it does not keep the
interpreter alive); while it has not, every further call is refused at once rather than queued
behind it, and once it has, its late answer is thrown away.
"""

from __future__ import annotations

import queue
import threading
from typing import Any, Callable

__all__ = ["Watched"]


class _Call:
    __slots__ = ("fn", "args", "answered", "value", "error")

    def __init__(self, fn: Callable[..., Any], args: tuple) -> None:
        self.fn, self.args = fn, args
        self.answered = threading.Lock()        # held until the worker has the answer (a cheap handoff)
        self.answered.acquire()
        self.value: Any = None
        self.error: BaseException | None = None


class Watched:
    """``plant`` behind ``reset()``/``step(u)``, each call answered within ``timeout`` seconds."""

    def __init__(self, plant: Any, timeout: float, name: str) -> None:
        self.plant, self.timeout, self.name = plant, timeout, name
        self.ninputs = getattr(plant, "ninputs", None)
        self.noutputs = getattr(plant, "noutputs", None)
        self._calls: queue.SimpleQueue = queue.SimpleQueue()
        self._late: _Call | None = None         # a call that timed out and may still be running
        self._late_what = ""
        self._thread: threading.Thread | None = None
        self._steps = 0

    def _serve(self) -> None:
        while True:
            call = self._calls.get()
            try:
                call.value = call.fn(*call.args)
            except BaseException as exc:        # handed to the caller, who raises it
                call.error = exc
            call.answered.release()

    def _call(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        if self._late is not None:
            if self._late.answered.locked():
                raise TimeoutError(f"plant {self.name}: still busy with {self._late_what}, which did not answer"
                                   f" within {self.timeout:g} s; {what} is not sent")
            self._late = None                   # it has finished since: its answer is thrown away
        if self._thread is None:
            self._thread = threading.Thread(target=self._serve, name=f"plant {self.name}", daemon=True)
            self._thread.start()
        call = _Call(fn, args)
        self._calls.put(call)
        if not call.answered.acquire(timeout=self.timeout):
            self._late, self._late_what = call, what
            raise TimeoutError(f"plant {self.name}: {what} did not answer within {self.timeout:g} s (step_timeout)")
        if call.error is not None:
            raise call.error
        return call.value

    def reset(self) -> Any:
        self._steps = 0
        return self._call("reset()", self.plant.reset)

    def step(self, u: Any) -> Any:
        self._steps += 1
        return self._call(f"step() number {self._steps} after reset()", self.plant.step, u)
