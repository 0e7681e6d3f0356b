"""Where a sweep's records go as each point finishes: a JSON-lines file.

Why JSON lines and not Parquet or Zarr: a record is appended with one ``write`` and flushed to disk
before the next point is taken, so a sweep killed at any moment loses at most the line being written
(a torn last line is recognised and dropped on reading); no extra library is needed to write it, and
``pandas.read_json(path, lines=True)`` reads it (the first line is the sweep's definition, every other
line one point). Parquet and Zarr are written in row groups or chunks, not one row at a time.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

from .._jsonl import Lock, append, read_lines, write_atomically
from ..exceptions import StoreError, StoreWarning

__all__ = ["Store", "KIND"]

#: 2: every line sealed with its checksum (:mod:`ilc_control._jsonl`); a store of kind 1 (unsealed,
#: written before) is read, its lines checked as before, and rewritten sealed
KIND = "ilc-control/sweep/2"
_OLD_KIND = "ilc-control/sweep/1"


class Store:
    """A JSON-lines file of one sweep: a header line with its definition, then one line per point.

    ``expected`` maps each point's index to what its record must say (its parameters and seed): a line
    that does not match the point it names, that names no point of this sweep, that is not a record at
    all, or whose checksum fails (edited or corrupted), is never served; it is dropped (with a
    :class:`~ilc_control.StoreWarning`) and the point computed again. The store is a context manager
    holding the file's lock (a second sweep writing it gets :class:`~ilc_control.StoreLockedError`).
    """

    def __init__(self, path: Any, spec: dict, spec_hash: str, expected: dict[int, dict] | None = None) -> None:
        if not isinstance(path, (str, os.PathLike)):
            raise TypeError(f"store: expected a file path, got {type(path).__name__} {path!r}")
        self.path = Path(path)
        if self.path.suffix != ".jsonl":
            raise ValueError(f"store: expected a path ending in .jsonl (JSON lines), got {str(self.path)!r}")
        self.spec, self.hash = spec, spec_hash
        self.expected = expected
        self.records: dict[int, dict] = {}
        self._lock = Lock(self.path)

    def __enter__(self) -> "Store":
        self._lock.__enter__()
        try:
            if self.path.exists() and self.path.stat().st_size:
                self._read()
                try:
                    with open(self.path, "a"):      # writable: found now, not after a point is computed
                        pass
                except OSError as exc:
                    raise OSError(exc.errno, f"store: cannot write {self.path} ({exc.strerror or exc}); give a"
                                  " path in a folder you can write to") from exc
            else:
                write_atomically(self.path, [self._header()])
        except BaseException:
            self._lock.__exit__()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        self._lock.__exit__()

    def _header(self) -> dict:
        return {"kind": KIND, "spec_hash": self.hash, "spec": self.spec}

    def _read(self) -> None:
        lines, torn = read_lines(self.path)
        header = lines[0].obj if lines else None
        kind = header.get("kind") if isinstance(header, dict) else None
        if kind not in (KIND, _OLD_KIND) or lines[0].status not in ("good", "unsealed"):
            raise StoreError(f"store: {self.path} is not a sweep store (its first line is not a sealed {KIND}"
                             " header); give a new path")
        old = kind == _OLD_KIND
        if lines[0].status != ("unsealed" if old else "good"):
            raise StoreError(f"store: {self.path}: its header does not match its checksum (edited or corrupted);"
                             " give a new path, or delete the file to start again")
        assert isinstance(header, dict)
        if header.get("spec_hash") != self.hash:
            raise StoreError(f"store: {self.path} holds another sweep (definition {header.get('spec_hash')},"
                             f" this one {self.hash}); give a new path, or delete the file to start again")
        kept, dropped = [self._header()], []
        for line in lines[1:]:
            reason = self._check(line.obj, line.status, old)
            if isinstance(reason, str):
                dropped.append(f"line {line.number}: {reason}")
            elif int(reason["index"]) not in self.records:
                self.records[int(reason["index"])] = reason
                kept.append(reason)
        if dropped:
            warnings.warn(f"store: {self.path}: {len(dropped)} line(s) do not belong to this sweep and are not used"
                          f" ({'; '.join(dropped[:3])}{'; ...' if len(dropped) > 3 else ''}); their points are"
                          " computed again", StoreWarning, stacklevel=5)
        if torn or dropped or old:
            # the point being written when the sweep stopped, and every line dropped, go; a store of the
            # earlier kind is written again sealed
            write_atomically(self.path, kept)

    def _check(self, rec: Any, status: str, old: bool) -> dict | str:
        """The record ``rec`` read with ``status``, or why it is not one of this sweep's."""
        if status == "tampered":
            return "its checksum does not match (edited or corrupted)"
        if status == "unsealed" and not old:
            return "it has no checksum"
        if status in ("not JSON", "not a record"):
            return status if status == "not JSON" else f"not a record ({type(rec).__name__})"
        index = rec.get("index")
        if isinstance(index, bool) or not isinstance(index, int):
            return f"index {index!r} is not a point's index"
        if self.expected is None:
            return rec
        want = self.expected.get(index)
        if want is None:
            return f"index {index} is not a point of this sweep (0..{len(self.expected) - 1})"
        wrong = [k for k, v in want.items() if rec.get(k) != v]
        if wrong:
            return f"point {index}: {', '.join(f'{k}={rec.get(k)!r} (expected {want[k]!r})' for k in wrong[:3])}"
        return rec

    def add(self, record: dict) -> None:
        append(self.path, record)
        self.records[int(record["index"])] = record
