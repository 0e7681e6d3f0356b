"""The plants an experiment drives: python-control systems and ``reset()/step(u)`` objects.

* a python-control ``StateSpace``, discrete with the process's sample time, or continuous (then
  sampled with a zero-order hold by python-control);
* a python-control ``NonlinearIOSystem``, discrete, or continuous (integrated over each sample with
  the input held, by scipy's ``solve_ivp``);
* any object with ``reset() -> y(0)`` and ``step(u) -> y(t + 1)`` (a rig's driver, a co-simulation):
  the :class:`Plant` protocol; :func:`plant_from_functions` makes one of two functions.
"""

from __future__ import annotations

import hashlib
import types
from typing import Any, Callable, Protocol, runtime_checkable

import control as ct
import numpy as np

from ..exceptions import DimensionError

__all__ = ["Plant", "FunctionPlant", "plant_from_functions", "as_plant", "fingerprint", "value_digest", "profile"]


@runtime_checkable
class Plant(Protocol):
    """What :class:`~ilc_control.Experiment` drives: ``reset()`` starts a trial and returns ``y(0)``;
    ``step(u)`` applies ``u`` for one sample and returns the next output. Optional: ``fingerprint()``, a
    string that changes with the plant (the store checks it on resume), and ``close()``."""

    def reset(self) -> Any:
        ...

    def step(self, u: Any) -> Any:
        ...


class FunctionPlant:
    """A :class:`Plant` of two functions (:func:`plant_from_functions`)."""

    def __init__(self, reset: Callable[[], Any], step: Callable[[Any], Any], fingerprint: str | None = None) -> None:
        for name, fn in (("reset", reset), ("step", step)):
            if not callable(fn):
                raise TypeError(f"{name}: expected a function, got {type(fn).__name__}")
        if fingerprint is not None and not isinstance(fingerprint, str):
            raise TypeError(f"fingerprint: expected a string or None, got {type(fingerprint).__name__}")
        self._reset, self._step = reset, step
        # taken now: the functions may capture a state they change as they run
        self._own = fingerprint if fingerprint is not None else f"{value_digest(reset)[0]}:{value_digest(step)[0]}"

    def reset(self) -> Any:
        return self._reset()

    def step(self, u: Any) -> Any:
        return self._step(u)

    def fingerprint(self) -> str:
        """The one given, else the two functions' code, defaults and captured values when it was made."""
        return self._own


def plant_from_functions(reset: Callable[[], Any], step: Callable[[Any], Any], *,
                         fingerprint: str | None = None) -> FunctionPlant:
    """A plant for :class:`~ilc_control.Experiment` from two functions: ``reset() -> y(0)`` and
    ``step(u) -> y(t + 1)``. Its store identity is ``fingerprint`` if given, else what the functions
    are when it is made (their code and the values they capture: a changed parameter is another plant;
    make it before the functions run, so that a rebuilt one resumes the same store).

    Examples
    --------
    >>> import numpy as np, ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=0)
    >>> state = {"x": np.zeros(2)}
    >>> def reset():
    ...     state["x"] = np.zeros(2)
    ...     return proc.C @ state["x"]
    >>> def step(u):
    ...     state["x"] = proc.A @ state["x"] + proc.B @ u
    ...     return proc.C @ state["x"]
    >>> plant = ilc.plant_from_functions(reset, step)
    >>> isinstance(plant, ilc.Plant)
    True
    >>> res = ilc.Experiment(ilc.cases.paper_gains(1, "indirect"), proc, plant).run(3)
    >>> bool(res.rms[-1] < res.rms[0])
    True
    """
    return FunctionPlant(reset, step, fingerprint)


def _feed(h: Any, v: Any, depth: int = 0) -> bool:
    """Feed what identifies ``v`` to the hash ``h``; False where only its type could be told."""
    if depth > 6:
        h.update(b"...")
        return False
    if v is None or isinstance(v, (bool, int, float, complex, str, bytes)):
        h.update(f"{type(v).__name__}:{v!r};".encode())
        return True
    if isinstance(v, (types.ModuleType, type)):        # a module or a class a function uses: by name
        h.update(f"{getattr(v, '__module__', '')}.{v.__qualname__ if isinstance(v, type) else v.__name__};".encode())
        return True
    if isinstance(v, np.ndarray):
        h.update(f"array{v.shape}{v.dtype};".encode())
        h.update(np.ascontiguousarray(v).tobytes())
        return True
    if isinstance(v, (list, tuple)):
        h.update(f"{type(v).__name__}[{len(v)}];".encode())
        return all([_feed(h, x, depth + 1) for x in v])
    if isinstance(v, dict):
        h.update(f"dict[{len(v)}];".encode())
        return all([_feed(h, k, depth + 1) and _feed(h, v[k], depth + 1) for k in sorted(v, key=repr)])
    if isinstance(v, types.CodeType):
        h.update(v.co_code + repr((v.co_names, v.co_varnames)).encode())
        return all([_feed(h, c, depth + 1) for c in v.co_consts])
    if isinstance(v, types.FunctionType):
        ok = _feed(h, v.__code__, depth + 1) and _feed(h, v.__defaults__, depth + 1)
        cells = [c.cell_contents for c in (v.__closure__ or ()) if c.cell_contents is not v]
        return _feed(h, cells, depth + 1) and ok
    if isinstance(v, types.MethodType):
        return _feed(h, v.__func__, depth + 1) and _feed(h, v.__self__, depth + 1)
    h.update(f"{type(v).__module__}.{type(v).__qualname__};".encode())
    if callable(getattr(type(v), "__call__", None)) and isinstance(getattr(type(v), "__call__"), types.FunctionType):
        _feed(h, type(v).__call__, depth + 1)
    state = getattr(v, "__dict__", None)
    return state is not None and _feed(h, state, depth + 1)


def value_digest(v: Any) -> tuple[str, bool]:
    """A digest of what ``v`` is (its numbers, or a function's code, defaults and captured values),
    and whether all of it could be read (False where an object was identified by its type only)."""
    h = hashlib.sha256()
    ok = _feed(h, v)
    return h.hexdigest()[:32], ok


def fingerprint(plant: Any) -> str | None:
    """What identifies the plant an experiment drives: a python-control system's matrices (or its
    update and output functions' code and parameters), its states and ``x0``; an object's own
    ``fingerprint()``; ``None`` for an object without one (its store cannot check it on resume)."""
    if isinstance(plant, (_LinearPlant, _NonlinearPlant)):
        return plant.fingerprint()
    own = getattr(plant, "fingerprint", None)
    if callable(own):
        return f"{type(plant).__qualname__}:{own()}"
    return None


class _LinearPlant:
    """A strictly proper discrete ``StateSpace`` behind ``reset``/``step``."""

    def __init__(self, sys: ct.StateSpace, x0: Any) -> None:
        if np.any(np.asarray(sys.D) != 0):
            raise ValueError("plant: expected a strictly proper system (D = 0): the law measures y(t) before it"
                             " issues u(t)")
        self.A, self.B, self.C = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C))
        self.x0 = np.zeros(self.A.shape[0]) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if self.x0.shape != (self.A.shape[0],):
            raise DimensionError(f"x0: expected {self.A.shape[0]} initial states, got shape {np.shape(x0)}")
        self.ninputs, self.noutputs = self.B.shape[1], self.C.shape[0]

    def fingerprint(self) -> str:
        return "StateSpace:" + value_digest([self.A, self.B, self.C, self.x0])[0]

    def reset(self) -> np.ndarray:
        self.x = self.x0.copy()
        return self.C @ self.x

    def step(self, u: np.ndarray) -> np.ndarray:
        self.x = self.A @ self.x + self.B @ u
        return self.C @ self.x


class _NonlinearPlant:
    """A python-control ``NonlinearIOSystem``: discrete (its update), or continuous (held input,
    integrated over one sample)."""

    def __init__(self, sys: Any, dt: float, x0: Any, params: dict | None) -> None:
        self.sys, self.dt, self.params = sys, dt, params or {}
        self.continuous = sys.isctime()
        n = sys.nstates
        self.x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if self.x0.shape != (n,):
            raise DimensionError(f"x0: expected {n} initial states, got shape {np.shape(x0)}")
        self.ninputs, self.noutputs = sys.ninputs, sys.noutputs

    def fingerprint(self) -> str:
        # the functions' code and what they capture, the parameters given and the system's own
        return "NonlinearIOSystem:" + value_digest([self.sys.updfcn, self.sys.outfcn, self.params,
                                                    getattr(self.sys, "params", {}), self.sys.nstates,
                                                    self.x0, self.dt, self.continuous])[0]

    def _y(self) -> np.ndarray:
        # strictly proper: the output of sample k does not depend on its input (zero is passed)
        return np.asarray(self.sys.output(self.k * self.dt, self.x, np.zeros(self.ninputs), self.params),
                          dtype=float).reshape(-1)

    def reset(self) -> np.ndarray:
        self.x, self.k = self.x0.copy(), 0
        return self._y()

    def step(self, u: np.ndarray) -> np.ndarray:
        t0 = self.k * self.dt
        if self.continuous:
            from scipy.integrate import solve_ivp

            sol = solve_ivp(lambda t, x: self.sys.dynamics(t, x, u, self.params), (t0, t0 + self.dt), self.x,
                            method="RK45", rtol=1e-8, atol=1e-10)
            if not sol.success:
                raise RuntimeError(f"plant: the integration over sample {self.k} failed ({sol.message})")
            self.x = sol.y[:, -1]
        else:
            self.x = np.asarray(self.sys.dynamics(t0, self.x, u, self.params), dtype=float).reshape(-1)
        self.k += 1
        return self._y()


def _dt(process: Any) -> float:
    dt = process.plant.dt
    return 1.0 if dt is True else float(dt)


def as_plant(plant: Any, process: Any, *, x0: Any = None, params: dict | None = None) -> Any:
    """The ``reset``/``step`` object an experiment drives, for any plant it accepts."""
    dt = _dt(process)
    if isinstance(plant, ct.StateSpace):
        if plant.isctime(strict=True):
            plant = ct.sample_system(plant, dt, method="zoh")
        elif plant.dt is not True and not np.isclose(float(plant.dt), dt):
            raise ValueError(f"plant: sample time {plant.dt} differs from the process's ({dt}); resample it first")
        return _LinearPlant(plant, x0)
    if isinstance(plant, ct.NonlinearIOSystem):
        if plant.isdtime(strict=True) and not np.isclose(float(plant.dt), dt):
            raise ValueError(f"plant: sample time {plant.dt} differs from the process's ({dt})")
        return _NonlinearPlant(plant, dt, x0, params)
    if isinstance(plant, ct.TransferFunction):
        return as_plant(ct.ss(plant), process, x0=x0)
    if callable(getattr(plant, "reset", None)) and callable(getattr(plant, "step", None)):
        return plant
    raise TypeError("plant: expected a control.StateSpace, a control.NonlinearIOSystem, or an object with"
                    f" reset() and step(u) methods, got {type(plant).__name__}")


def profile(name: str, value: Any, rows: int, T: int) -> np.ndarray:
    """An offset as ``(T, rows)``: a number, ``rows`` numbers, or ``(rows, T)`` samples."""
    if value is None:
        return np.zeros((T, rows))
    arr = np.asarray(value, dtype=float)
    if arr.ndim <= 1 and arr.size in (1, rows):
        return np.tile(arr.reshape(1, -1) if arr.size == rows else np.full((1, rows), float(arr)), (T, 1))
    if arr.shape == (rows, T):
        return arr.T.copy()
    if rows == 1 and arr.shape == (T,):
        return arr.reshape(T, 1)
    raise DimensionError(f"{name}: expected a number, {rows} numbers or shape ({rows}, {T}), got shape {arr.shape}")
