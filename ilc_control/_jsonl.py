"""How every store the toolbox writes reaches the disk and is read back: JSON lines, sealed and locked.

An experiment's trials and a sweep's points are both kept as a file of JSON lines: a header (what the
file is the store of), then one record per line. This module is the one place that writes and reads
those lines, so the two stores share their guarantees:

* **sealed**: every line carries ``"sum"``, a SHA-256 digest of the canonical JSON of the rest of
  the line (sorted keys, no spaces). A line edited by hand or corrupted on disk no longer matches its
  digest and is classified ``"tampered"``, never served as if it were what was computed.
* **atomic header**: a new store is written to a temporary file, fsynced, and renamed over the path
  (and the folder fsynced), so an interruption leaves no file or a whole one.
* **appends** are one ``write`` each, fsynced; one that finds the file's last line without its
  newline (a record written by a run killed before the newline) first adds the newline.
* **locked**: a run that writes holds an advisory lock on ``<store>.lock`` (``flock``; released by
  the system when the process ends, however it ends); a second writer gets
  :class:`~ilc_control.exceptions.StoreLockedError` at once, naming the holder.
* **classified reading**: :func:`read_lines` gives each line's status (``"good"``, ``"tampered"``,
  ``"unsealed"``, ``"not JSON"``, ``"not a record"``) and whether the last line is torn; each store
  decides what a status means for it (an experiment refuses, a sweep drops and recomputes).

OSErrors are raised again with the path and what to do about it.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .exceptions import StoreLockedError

__all__ = ["SUM", "digest", "seal", "Line", "read_lines", "write_atomically", "append", "truncate", "Lock"]

#: the field of every line that holds its digest
SUM = "sum"


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True).encode()


def digest(obj: dict) -> str:
    """The SHA-256 digest (hex) of ``obj`` without its ``"sum"`` field, over its canonical JSON."""
    return hashlib.sha256(_canonical({k: v for k, v in obj.items() if k != SUM})).hexdigest()


def seal(obj: dict) -> dict:
    """``obj`` with its digest in ``"sum"``."""
    return {**{k: v for k, v in obj.items() if k != SUM}, SUM: digest(obj)}


def _line(obj: dict) -> bytes:
    return json.dumps(seal(obj), allow_nan=True).encode() + b"\n"


@dataclass
class Line:
    """One non-blank line of a store: its number (from 1), its status, its object (without ``"sum"``)
    and where it ends in the file (the byte after its newline)."""

    number: int
    status: str
    obj: Any
    end: int


def _classify(raw: bytes) -> tuple[str, Any]:
    try:
        obj = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return "not JSON", None
    if not isinstance(obj, dict):
        return "not a record", obj
    s = obj.pop(SUM, None)
    if s is None:
        return "unsealed", obj
    if s != digest(obj):
        return "tampered", obj
    return "good", obj


def _oserror(exc: OSError, path: Path, doing: str) -> OSError:
    return OSError(exc.errno, f"store {path}: cannot {doing} it ({exc.strerror or exc}); give a path in a folder"
                   " you can write to, or make the file writable")


def read_lines(path: Path) -> tuple[list[Line], bool]:
    """Every non-blank line of ``path`` with its status, and whether the last one is torn (not JSON and
    not ended by a newline: a write cut by an interruption; it is left out of the lines)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise _oserror(exc, path, "read") from exc
    pos = 3 if raw.startswith(b"\xef\xbb\xbf") else 0      # a byte-order mark an editor added is not data
    out: list[Line] = []
    torn = False
    for number, chunk in enumerate(raw[pos:].split(b"\n"), start=1):
        end = pos + len(chunk) + 1
        last = end > len(raw)
        if chunk.strip():
            status, obj = _classify(chunk)
            if last and status == "not JSON":
                torn = True
            else:
                out.append(Line(number, status, obj, min(end, len(raw))))
        pos = end
    return out, torn


def write_atomically(path: Path, objs: list[dict]) -> None:
    """Write ``objs`` as the sealed lines of ``path``: a temporary file, fsynced, renamed over it."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            f.write(b"".join(_line(o) for o in objs))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise _oserror(exc, path, "write") from exc
    try:
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)            # the rename itself is durable
        finally:
            os.close(fd)
    except OSError:                 # some file systems (and Windows) cannot fsync a folder
        pass


def append(path: Path, obj: dict) -> None:
    """Append ``obj`` as one sealed line and fsync; a last line without its newline gets it first."""
    try:
        with open(path, "a+b") as f:
            size = f.seek(0, os.SEEK_END)
            head = b""
            if size:
                f.seek(size - 1)
                if f.read(1) != b"\n":
                    head = b"\n"
            f.write(head + _line(obj))
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise _oserror(exc, path, "write") from exc


def truncate(path: Path, size: int) -> None:
    """Cut ``path`` to its first ``size`` bytes (a torn last line goes; whole records stay)."""
    try:
        with open(path, "r+b") as f:
            f.truncate(size)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise _oserror(exc, path, "repair") from exc


class Lock:
    """The advisory lock of the store ``path`` while a run writes it (a context manager).

    The lock is on ``<path>.lock``, not on the store (whose header is renamed into place, a new file):
    ``flock`` on POSIX, ``msvcrt.locking`` on Windows, both released by the system when the process
    ends. The file keeps the holder's process id, host and start time for the message a second writer
    gets; it is left in place (removing it would let two writers lock two different files).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.lock_path = path.with_name(path.name + ".lock")
        self._fd: int | None = None

    def __enter__(self) -> "Lock":
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise _oserror(exc, self.path, "lock") from exc
        try:
            _lock(fd)
        except OSError:
            try:
                os.lseek(fd, 0, os.SEEK_SET)
                holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
            finally:
                os.close(fd)
            raise StoreLockedError(f"store {self.path}: another run is writing it ({holder}); wait until it ends"
                                   " (a stopped run releases it), or give another file") from None
        me = f"process {os.getpid()} on {socket.gethostname()}, since {time.strftime('%Y-%m-%d %H:%M:%S')}"
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, me.encode())
        self._fd = fd
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._fd is not None:
            try:
                os.ftruncate(self._fd, 0)
                _unlock(self._fd)
            finally:
                os.close(self._fd)
                self._fd = None


try:
    import fcntl

    def _lock(fd: int) -> None:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)

    def _unlock(fd: int) -> None:
        fcntl.flock(fd, fcntl.LOCK_UN)
except ImportError:                     # Windows
    import msvcrt

    def _lock(fd: int) -> None:
        os.lseek(fd, 0, os.SEEK_SET)
        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)      # type: ignore[attr-defined]

    def _unlock(fd: int) -> None:
        os.lseek(fd, 0, os.SEEK_SET)
        msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)      # type: ignore[attr-defined]
