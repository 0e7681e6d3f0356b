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
from pathlib import Path
from typing import Any

__all__ = ["Store", "KIND"]

KIND = "ilc-control/sweep/1"


class Store:
    """A JSON-lines file of one sweep: a header line with its definition, then one line per point."""

    def __init__(self, path: Any, spec: dict, spec_hash: str) -> None:
        if not isinstance(path, (str, os.PathLike)):
            raise TypeError(f"store: expected a file path, got {type(path).__name__} {path!r}")
        self.path = Path(path)
        if self.path.suffix != ".jsonl":
            raise ValueError(f"store: expected a path ending in .jsonl (JSON lines), got {str(self.path)!r}")
        self.spec, self.hash = spec, spec_hash
        self.records: dict[int, dict] = {}
        if self.path.exists() and self.path.stat().st_size:
            self._read()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "w") as f:
                f.write(json.dumps({"kind": KIND, "spec_hash": spec_hash, "spec": spec}) + "\n")
                f.flush()
                os.fsync(f.fileno())

    def _read(self) -> None:
        text = self.path.read_text()
        lines = text.split("\n")
        torn = lines.pop()          # "" when the file ends with a newline; else a line cut by an interruption
        try:
            header = json.loads(lines[0]) if lines else {}
        except json.JSONDecodeError:
            header = {}
        if header.get("kind") != KIND:
            raise ValueError(f"store: {self.path} is not a sweep store (its first line is not a {KIND} header)")
        if header.get("spec_hash") != self.hash:
            raise ValueError(f"store: {self.path} holds another sweep (definition {header.get('spec_hash')},"
                             f" this one {self.hash}); give a new path, or delete the file to start again")
        for i, line in enumerate(lines[1:], start=2):
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                raise ValueError(f"store: line {i} of {self.path} is not JSON") from None
            self.records[int(rec["index"])] = rec
        if torn:
            # the point being written when the sweep stopped is computed again; its line goes
            self.path.write_text(text[:len(text) - len(torn)])

    def add(self, record: dict) -> None:
        with open(self.path, "a") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.records[int(record["index"])] = record
