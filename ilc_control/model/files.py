"""A process for the command line: a JSON file (``json.dumps(process.to_dict())``, read back by
:meth:`BatchProcess.from_dict`), or ``package.module:factory``, a function of no arguments returning a
``BatchProcess`` (a plant defined in code)."""

from __future__ import annotations

import dataclasses
import functools
import importlib
import json
from pathlib import Path
from typing import Any

from .process import BatchProcess

__all__ = ["load_process", "process_at", "process_factory"]


def load_process(ref: str) -> BatchProcess:
    """A process from a JSON file (:meth:`BatchProcess.to_dict`) or a ``package.module:factory`` reference."""
    if not isinstance(ref, str):
        raise TypeError(f"process: expected a file name or 'module:factory', got {type(ref).__name__}")
    path = Path(ref)
    if path.suffix.lower() == ".json" or path.exists():
        try:
            data = json.loads(path.read_text())
        except OSError as exc:
            raise ValueError(f"process {ref}: cannot read it ({exc.strerror or exc})") from exc
        except json.JSONDecodeError as exc:
            raise ValueError(f"process {ref}: not JSON ({exc.msg}, line {exc.lineno})") from exc
        return BatchProcess.from_dict(data)
    module, sep, name = ref.partition(":")
    if not sep or not module or not name:
        raise ValueError(f"process: expected a JSON file or 'package.module:factory', got {ref!r}")
    try:
        factory = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"process {ref}: cannot import it ({exc})") from exc
    proc = factory()
    if not isinstance(proc, BatchProcess):
        raise TypeError(f"process {ref}: the factory returned a {type(proc).__name__}, expected a BatchProcess")
    return proc


def process_at(ref: str, tau: int | None = None) -> BatchProcess:
    """The process of ``ref`` (as :func:`load_process`) with its delay set to ``tau`` (its own if None): a
    sweep's factory for a process file, ``functools.partial(process_at, "plant.json")``, which a store can
    name and a worker process can import."""
    proc = load_process(ref)
    if tau is None or tau == proc.tau:
        return proc
    return dataclasses.replace(proc, tau=int(tau), tau_range=None, delay_varies="constant")   # the point: one delay


def process_factory(ref: str) -> Any:
    """A sweep's factory for ``--process``: a ``module:factory`` reference is that factory, a JSON file
    :func:`process_at` bound to it."""
    path = Path(ref)
    if path.suffix.lower() == ".json" or path.exists():
        load_process(ref)                   # a bad file refused now, not at every point
        return functools.partial(process_at, str(path.resolve()))
    module, _, name = ref.partition(":")
    load_process(ref)
    return getattr(importlib.import_module(module), name)
