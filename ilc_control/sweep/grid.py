"""A sweep: the grid of points (process parameters x design parameters) and a seed for each point."""

from __future__ import annotations

import functools
import hashlib
import inspect
import itertools
import json
import numbers
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_int, as_tolerance, choice
from ..model import DISTURBANCE_KINDS, UNCERTAINTY_MODES

__all__ = ["Sweep", "Point", "Settings", "LAWS"]

LAWS = ("indirect", "direct")


def _scalar(name: str, value: Any) -> int | float | str | bool:
    # what a point's parameter may be: a JSON scalar, so that the store and a data frame hold it as is
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        v = float(value)
        if not np.isfinite(v):
            raise ValueError(f"{name}: expected finite values, got {value!r}")
        return v
    if isinstance(value, str):
        return value
    raise TypeError(f"{name}: expected numbers or strings to sweep over, got {type(value).__name__} {value!r}")


def _values(name: str, value: Any) -> list:
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        value = [value]
    out = [_scalar(name, v) for v in value]
    if not out:
        raise ValueError(f"{name}: expected at least one value, got none")
    if len(set(out)) != len(out):
        raise ValueError(f"{name}: a value is given twice in {out}")
    return out


def _match_defaults(sig: inspect.Signature, params: dict[str, list]) -> None:
    """A value whose kind differs from the factory's numeric default (``tau=["4"]`` for ``tau=4``) is
    refused here, not recorded as an error at every point."""
    for name, values in params.items():
        p = sig.parameters.get(name)
        default = None if p is None else p.default
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            continue
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TypeError(f"{name}: expected numbers (the factory's default is {default!r}), got {v!r}")


@dataclass(frozen=True)
class Settings:
    """What every point does besides its parameters."""

    uncertainty: str
    realisations: int
    trials: int
    certified_radius: bool
    tolerance: float


@dataclass(frozen=True)
class Point:
    """One point of the grid: its index, its parameters, and its own seed."""

    index: int
    process: dict
    radius: float
    law: str
    disturbance: str
    seed: np.random.SeedSequence

    @property
    def params(self) -> dict:
        return {**self.process, "radius": self.radius, "law": self.law, "disturbance": self.disturbance}

    @property
    def identity(self) -> dict:
        """What this point's record must say: its parameters and its seed (a store checks each line)."""
        return {"index": self.index, **self.params,
                "seed": [int(self.seed.entropy), *map(int, self.seed.spawn_key)]}  # type: ignore[arg-type]


def factory_identity(factory: Any) -> str:
    """The factory's name, and for a ``functools.partial`` its bound arguments: part of the sweep's hash,
    so that two sweeps with different factories never share a store.

    A lambda or a function defined inside another has no name a store could keep (every lambda was
    ``__main__.<lambda>``) and cannot be sent to a worker process: refused.
    """
    if isinstance(factory, functools.partial):
        args = ", ".join([*map(repr, factory.args), *(f"{k}={v!r}" for k, v in sorted(factory.keywords.items()))])
        return f"functools.partial({factory_identity(factory.func)}{', ' if args else ''}{args})"
    qualname = getattr(factory, "__qualname__", None)
    module = getattr(factory, "__module__", None)
    if qualname is None or module is None:
        qualname = getattr(type(factory), "__qualname__", None)
        module = getattr(type(factory), "__module__", None)
        if qualname is None or module is None:
            raise TypeError(f"factory: cannot name {factory!r}; give a function defined at module level")
        return f"{module}.{qualname}(instance {factory!r})"
    if "<lambda>" in qualname or "<locals>" in qualname:
        raise TypeError(f"factory: {module}.{qualname} is a lambda or a function defined inside another; a store"
                        " cannot tell two of them apart and a worker process cannot import it: define it at"
                        " module level (functools.partial of such a function is fine)")
    return f"{module}.{qualname}"


class Sweep:
    """Design, certify and simulate every point of a grid of processes and designs.

    Parameters
    ----------
    factory : callable
        Builds the :class:`~ilc_control.BatchProcess` of a point from keyword arguments, e.g.
        ``ilc.cases.injection_molding``; the process's uncertainty radius is replaced by the point's.
    laws : "indirect", "direct" or a sequence of them
        The indirect scheme (Theorem 1 inner loop, Theorem 3 learning law, for the loop that runs) and
        the direct law ((66)/(68)/(70) with learning gains for the loop that runs).
    disturbance : str or sequence of str
        ``"none"``, ``"repetitive"`` or ``"nonrepetitive"``: designed for and simulated with.
    radius : float or sequence of float
        The uncertainty radius each point's process has, is designed for and is certified at.
    uncertainty : {"repeated", "fresh", "none"}
        How kappa(t) varies in the simulation (see :meth:`ilc_control.ILCLoop.run`).
    realisations, trials : int
        Of the Monte-Carlo simulation of every designed point (only the RMS is kept).
    seed : int
        Point i simulates with the i-th child of ``numpy.random.SeedSequence(seed)``: its numbers do not
        depend on which worker ran it, or when.
    certified_radius : bool
        Also find the certified radius of every designed law (one SDP and its certificate; the slowest measure).
    **process_params
        Parameters of ``factory`` to sweep over (a value or a sequence of values each), e.g.
        ``tau=range(0, 21)``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> sweep = ilc.Sweep(ilc.cases.injection_molding, tau=[0, 4], radius=[0.1, 0.3], realisations=4, trials=5)
    >>> len(sweep), sweep.points[3].params
    (4, {'tau': 4, 'radius': 0.3, 'law': 'indirect', 'disturbance': 'repetitive'})
    """

    def __init__(self, factory: Callable[..., Any], *, laws: Any = "indirect", disturbance: Any = "repetitive",
                 radius: Any = 0.5, uncertainty: str = "repeated", realisations: int = 100, trials: int = 30,
                 seed: int = 0, certified_radius: bool = False, tolerance: float = 1e-2,
                 **process_params: Any) -> None:
        if not callable(factory):
            raise TypeError(f"factory: expected a callable that returns a BatchProcess, got {factory!r}")
        try:
            sig = inspect.signature(factory)
        except (TypeError, ValueError):
            sig = None
        if sig is not None and not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
            unknown = sorted(set(process_params) - set(sig.parameters))
            if unknown:
                raise TypeError(f"{', '.join(unknown)}: not parameters of {getattr(factory, '__name__', factory)}"
                                f" (it takes {', '.join(sig.parameters) or 'none'})")
        factory_identity(factory)         # refused now if it cannot be named (nor sent to a worker)
        self.factory = factory
        self.process_params = {k: _values(k, v) for k, v in process_params.items()}
        if sig is not None:
            _match_defaults(sig, self.process_params)
        self.laws = [choice("laws", v, LAWS) for v in _values("laws", laws)]
        self.disturbances = [choice("disturbance", v, DISTURBANCE_KINDS) for v in _values("disturbance", disturbance)]
        radii = _values("radius", radius)
        bad = [v for v in radii if isinstance(v, (bool, str)) or not isinstance(v, numbers.Real)]
        if bad:         # radius="0.5" was accepted and became 0.5
            raise TypeError(f"radius: expected numbers, got {bad!r}")
        self.radii = [float(v) for v in radii]
        if any(r <= 0 for r in self.radii):
            raise ValueError(f"radius: expected positive values, got {self.radii}")
        choice("uncertainty", uncertainty, tuple(m for m in UNCERTAINTY_MODES if m != "fixed"))
        if not isinstance(certified_radius, bool):
            raise TypeError(f"certified_radius: expected True or False, got {certified_radius!r}")
        self.settings = Settings(uncertainty=uncertainty,
                                 realisations=as_int("realisations", realisations, minimum=1),
                                 trials=as_int("trials", trials, minimum=2), certified_radius=certified_radius,
                                 tolerance=as_tolerance("tolerance", tolerance))
        self.seed = as_int("seed", seed, minimum=0)       # a sweep's seeds are spawned from it
        names = list(self.process_params)
        # the order of itertools.product over (process parameters..., radius, law, disturbance), built
        # from typed parts: one product over axes of mixed types types every entry as their union
        combos = [(dict(zip(names, values)), r, law, dist)
                  for values in itertools.product(*self.process_params.values())
                  for r in self.radii for law in self.laws for dist in self.disturbances]
        seeds = np.random.SeedSequence(self.seed).spawn(len(combos))
        self.points = [Point(i, params, r, law, dist, seeds[i]) for i, (params, r, law, dist) in enumerate(combos)]

    def __len__(self) -> int:
        return len(self.points)

    def __repr__(self) -> str:
        axes = ", ".join(f"{k}={len(v)}" for k, v in {**self.process_params, "radius": self.radii,
                                                          "laws": self.laws, "disturbance": self.disturbances}.items())
        return f"Sweep({getattr(self.factory, '__name__', 'factory')}, {axes}: {len(self)} points)"

    def spec(self) -> dict:
        """Everything that decides the numbers of the sweep, as JSON data (the store keeps it)."""
        return {"factory": factory_identity(self.factory),
                "process_params": self.process_params, "radius": self.radii, "laws": self.laws,
                "disturbance": self.disturbances, "seed": self.seed,
                "settings": self.settings.__dict__}

    def spec_hash(self) -> str:
        return hashlib.sha256(json.dumps(self.spec(), sort_keys=True).encode()).hexdigest()[:16]

    def run(self, *, client: Any = None, workers: int | None = None, store: Any = None,
            progress: bool = True) -> Any:
        """Evaluate every point not yet in ``store``; see :func:`ilc_control.sweep.run.run_sweep`."""
        from .run import run_sweep
        return run_sweep(self, client=client, workers=workers, store=store, progress=progress)
