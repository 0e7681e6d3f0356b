"""The experiment's JSON-lines store: a header (the experiment's identity), then one record per
completed trial, each appended and fsynced.

Reading it back keeps every complete trial: a torn last line (an interruption while writing) is cut
off, a complete last record missing its newline gets it (so the next append starts a line of its
own), and a header torn before any trial was stored is written again. Anything else that is not the
store of this experiment is refused with the path and the reason.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

__all__ = ["read_store", "append_record"]


def append_record(path: Path, obj: dict, mode: str = "a") -> None:
    """Write ``obj`` as one line and fsync (``mode="w"``: a new store)."""
    try:
        with open(path, mode) as f:
            f.write(json.dumps(obj, allow_nan=True) + "\n")
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise OSError(exc.errno, f"store {path}: cannot write it ({exc.strerror}); choose a writable file") from exc


def read_store(path: Path, identity: dict[str, Any]) -> list[dict]:
    """The records of the experiment ``identity`` in ``path`` (a new store gets its header)."""
    try:
        if not path.exists() or path.stat().st_size == 0:
            path.parent.mkdir(parents=True, exist_ok=True)
            append_record(path, {"experiment": identity}, "w")
            return []
        raw = path.read_bytes()
    except OSError as exc:
        raise OSError(exc.errno, f"store {path}: cannot open it ({exc.strerror}); choose a readable file") from exc
    lines = raw.split(b"\n")
    good, header = 0, None
    records: list[dict] = []
    for i, line in enumerate(lines):
        if not line.strip():
            good += len(line) + 1
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            if i >= len(lines) - 2:         # a torn last line: an interruption while writing
                if header is None:          # the header itself: nothing was stored yet
                    append_record(path, {"experiment": identity}, "w")
                    return []
                break
            raise ValueError(f"store {path}: line {i + 1} is not JSON; not an experiment store") from None
        if header is None:
            header = obj.get("experiment") if isinstance(obj, dict) else None
            if header is None:
                raise ValueError(f"store {path}: not an experiment store (no header line)")
            if json.loads(json.dumps(identity)) != header:
                raise ValueError(f"store {path}: holds another experiment (law, process, plant, noise, seed"
                                 " or offsets differ); use another file")
        else:
            if not isinstance(obj, dict) or obj.get("trial") != len(records) or "state" not in obj:
                raise ValueError(f"store {path}: line {i + 1} is not the record of trial {len(records)}"
                                 f" (got {'trial ' + repr(obj.get('trial')) if isinstance(obj, dict) else repr(obj)[:40]})")
            records.append(obj)
        good += len(line) + 1
    try:
        if good < len(raw):
            with open(path, "r+b") as f:        # the torn line goes; the complete trials stay
                f.truncate(good)
                f.flush()
                os.fsync(f.fileno())
        elif not raw.endswith(b"\n"):           # a complete last record without its newline
            with open(path, "ab") as f:
                f.write(b"\n")
                f.flush()
                os.fsync(f.fileno())
    except OSError as exc:
        raise OSError(exc.errno, f"store {path}: cannot repair it ({exc.strerror}); choose a writable file") from exc
    return records
