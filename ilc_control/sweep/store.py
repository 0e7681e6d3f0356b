"""Where a sweep's records go as each point finishes: a JSON-lines file.

Why JSON lines and not Parquet or Zarr: a record is appended with one ``write`` and flushed to disk
before the next point is taken, so a sweep killed at any moment loses at most the line being written
(a torn last line is recognised and dropped on reading); no extra library is needed to write it, and
``pandas.read_json(path, lines=True)`` reads it (the first line is the sweep's definition, every other
line one point). Parquet and Zarr are written in row groups or chunks, not one row at a time.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any

__all__ = ["Store", "KIND"]

KIND = "ilc-control/sweep/1"


class Store:
    """A JSON-lines file of one sweep: a header line with its definition, then one line per point.

    ``expected`` maps each point's index to what its record must say (its parameters and seed): a line
    that does not match the point it names, that names no point of this sweep, or that is not a record
    at all, is never served; it is dropped (with a warning) and the point computed again.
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
        try:
            if self.path.exists() and self.path.stat().st_size:
                self._read()
                with open(self.path, "a"):      # writable: found now, not after a point is computed
                    pass
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._write_atomically([json.dumps({"kind": KIND, "spec_hash": spec_hash, "spec": spec})])
        except OSError as exc:
            raise OSError(f"store: cannot write {self.path} ({exc.strerror or exc}); give a path in a folder you"
                          " can write to") from exc

    def _write_atomically(self, lines: list[str]) -> None:
        # a temporary file, fsynced, then renamed over the store: a failure or a kill at any moment
        # leaves either the old file or the new one, never a truncated one
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", encoding="utf-8") as f:
            f.write("".join(line + "\n" for line in lines))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        try:
            fd = os.open(self.path.parent, os.O_RDONLY)
            try:
                os.fsync(fd)            # the rename itself is durable
            finally:
                os.close(fd)
        except OSError:                 # some file systems cannot fsync a directory
            pass

    def _read(self) -> None:
        text = self.path.read_text(encoding="utf-8-sig")        # a byte-order mark an editor added is not data
        lines = text.split("\n")
        torn = lines.pop()          # "" when the file ends with a newline; else a line cut by an interruption
        lines = [line for line in lines if line.strip()]
        try:
            header = json.loads(lines[0]) if lines else {}
        except json.JSONDecodeError:
            header = {}
        if not isinstance(header, dict) or header.get("kind") != KIND:
            raise ValueError(f"store: {self.path} is not a sweep store (its first line is not a {KIND} header)")
        if header.get("spec_hash") != self.hash:
            raise ValueError(f"store: {self.path} holds another sweep (definition {header.get('spec_hash')},"
                             f" this one {self.hash}); give a new path, or delete the file to start again")
        kept, dropped = [lines[0]], []
        for i, line in enumerate(lines[1:], start=2):
            reason = self._check(line)
            if isinstance(reason, str):
                dropped.append(f"line {i}: {reason}")
            else:
                self.records.setdefault(int(reason["index"]), reason)
                kept.append(line)
        if dropped:
            warnings.warn(f"store: {self.path}: {len(dropped)} line(s) do not belong to this sweep and are not used"
                          f" ({'; '.join(dropped[:3])}{'; ...' if len(dropped) > 3 else ''}); their points are"
                          " computed again", RuntimeWarning, stacklevel=4)
        if torn or dropped:
            # the point being written when the sweep stopped, and every line dropped, go
            self._write_atomically(kept)

    def _check(self, line: str) -> dict | str:
        """The record on ``line``, or why it is not one of this sweep's."""
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            return "not JSON"
        if not isinstance(rec, dict):
            return f"not a record ({type(rec).__name__})"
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
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.records[int(record["index"])] = record
