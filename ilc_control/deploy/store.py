"""The experiment's store: a header (the experiment's identity), then one record per completed trial,
each sealed with its checksum, appended and fsynced (:mod:`ilc_control._jsonl` writes and reads the lines).

Reading it back keeps every complete trial: a torn last line (an interruption while writing) is cut
off, a complete last record missing its newline gets it with the next append, and a header torn
before any trial was stored is written again. Everything else that is not a whole, sealed record of
this experiment, in order, is refused (:class:`~ilc_control.StoreError`, or
:class:`~ilc_control.StoreTamperedError` for a line whose checksum fails): an experiment never learns
on from a trial it did not compute.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from .._jsonl import append, read_lines, truncate, write_atomically
from ..exceptions import StoreError, StoreTamperedError
from .plants import value_digest

__all__ = ["read_store", "append_record", "experiment_identity"]


def append_record(path: Path, obj: dict) -> None:
    """Append the record ``obj`` (sealed) and fsync."""
    append(path, obj)


def _new(path: Path, identity: dict[str, Any]) -> list[dict]:
    write_atomically(path, [{"experiment": identity}])
    return []


def read_store(path: Path, identity: dict[str, Any]) -> list[dict]:
    """The records of the experiment ``identity`` in ``path`` (a new store gets its header)."""
    if not path.exists() or path.stat().st_size == 0:
        return _new(path, identity)
    lines, torn = read_lines(path)
    if not lines:
        if torn:                            # the header itself was torn: nothing was stored yet
            return _new(path, identity)
        raise StoreError(f"store {path}: holds no header line; not an experiment store (give another file)")
    head = lines[0]
    header = head.obj.get("experiment") if isinstance(head.obj, dict) else None
    if header is None:
        raise StoreError(f"store {path}: not an experiment store (its first line is not an experiment's header);"
                         " give another file")
    if head.status == "unsealed":
        raise StoreError(f"store {path}: written by an earlier version of ilc-control (store schema"
                         f" {header.get('schema', '?')}, without checksums or the plant's fingerprint), so a resume"
                         " could not check it; start a new store (the old file stays readable as JSON lines)")
    if head.status != "good":
        raise StoreTamperedError(f"store {path}: line 1 (the header) does not match its checksum (edited or"
                                 " corrupted); restore the file or start a new store")
    if json.loads(json.dumps(identity)) != header:
        differ = sorted(k for k in set(header) | set(identity) if header.get(k) != json.loads(json.dumps(identity.get(k))))
        raise StoreError(f"store {path}: holds another experiment (its {', '.join(differ)} differ from this one's);"
                         " use another file")
    records: list[dict] = []
    for line in lines[1:]:
        if line.status == "tampered":
            raise StoreTamperedError(f"store {path}: line {line.number} (trial {line.obj.get('trial')!r}) does not match"
                                     " its checksum (edited or corrupted); the experiment does not learn on from it."
                                     " Restore the file, or cut it before that line to run the trial again")
        obj = line.obj
        if line.status != "good" or obj.get("trial") != len(records) or "state" not in obj:
            got = f"trial {obj.get('trial')!r}" if isinstance(obj, dict) else repr(obj)[:40]
            raise StoreError(f"store {path}: line {line.number} is not the sealed record of trial {len(records)}"
                             f" (got {got}, {line.status}); not this experiment's store in order")
        records.append(obj)
    if torn:
        truncate(path, lines[-1].end)       # the torn line goes; the complete trials stay
    return records


def experiment_identity(ex: Any, schema: int) -> dict[str, Any]:
    """What a store must match to be resumed by the experiment ``ex``: the law it started with, the
    process, the plant's fingerprint, the noise (a callable by its code), the seed, the offsets, the limits."""
    h = hashlib.sha256()
    for a in (ex.u_offset, ex.y_offset):
        h.update(np.ascontiguousarray(a).tobytes())
    rt = ex.runtime
    noise = ex.noise if not callable(ex.noise) else \
        f"{getattr(ex.noise, '__qualname__', 'callable')}:{value_digest(ex.noise)[0]}"
    return {"schema": schema, "law": rt.law.to_dict(), "process": rt.fingerprint,
            "plant": ex._plant_id or f"{ex._plant_name} (not identified)", "noise": noise, "seed": ex.seed,
            "contains_delay": ex.contains_delay, "offsets": h.hexdigest()[:16],
            "u_min": None if rt.u_min is None else rt.u_min.tolist(),
            "u_max": None if rt.u_max is None else rt.u_max.tolist(), "feedback_trial0": rt.feedback_trial0,
            **({"adapt_delay": True} if ex.adapt_delay else {}),
            **({"learn_per_delay": True} if getattr(ex, "per_delay", None) is not None else {})}
