"""Output folders, atomic writes, checksums and run locks (used by every command that writes)."""

from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import tempfile
from pathlib import Path

from .errors import FileFormatError, OutputError, RunLockedError

__all__ = ["output_dir", "atomic_write_bytes", "atomic_write_text", "sha256_of", "RunLock", "read_json",
           "strict_json"]


def output_dir(path, what: str = "output folder") -> Path:
    """Create ``path`` (and its parents) as a writable folder, or raise :class:`OutputError`
    saying why it cannot be one."""
    p = Path(path)
    for parent in [p, *p.parents]:
        if parent.exists() and not parent.is_dir():
            where = "is a file" if parent == p else f"lies under the file {parent}"
            raise OutputError(f"{what} {p} {where}; give a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".homatt-write-test-"):
            pass
    except OSError as exc:
        raise OutputError(f"{what} {p} is not writable: {exc.strerror or exc}") from None
    return p


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (never half a file)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half-written)."""
    atomic_write_bytes(path, text.encode())


def sha256_of(path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _finite(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if hasattr(obj, "item") and getattr(obj, "shape", None) == ():  # NumPy scalars
        return _finite(obj.item())
    if hasattr(obj, "tolist"):
        return _finite(obj.tolist())
    return obj


def strict_json(obj, indent: int = 2) -> str:
    """JSON that strict parsers accept: NaN and infinities (a time never reached, a norm not
    monitored) are written as ``null``."""
    return json.dumps(_finite(obj), indent=indent, allow_nan=False)


def read_json(path, what: str = "file"):
    """``json.load`` of ``path``, or :class:`FileFormatError` naming it."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise FileFormatError(f"{what} {path} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(f"{what} {path} is not readable JSON: {exc}") from None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunLock:
    """``folder/.homatt.lock``: one run at a time per output folder.

    Taken with ``O_EXCL``; it names the host and process holding it.  A lock left by a process
    that no longer exists (on this host) is taken over; any other raises :class:`RunLockedError`.
    """

    def __init__(self, folder):
        self.path = Path(folder) / ".homatt.lock"
        self.held = False

    def __enter__(self):
        me = {"host": socket.gethostname(), "pid": os.getpid()}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    holder = json.loads(self.path.read_text() or "{}")
                except (OSError, json.JSONDecodeError):
                    holder = {}
                if holder.get("host") == me["host"] and isinstance(holder.get("pid"), int) \
                        and not _alive(holder["pid"]):
                    self.path.unlink(missing_ok=True)  # stale: its process is gone
                    continue
                raise RunLockedError(
                    f"{self.path.parent} is in use by another run (process {holder.get('pid', '?')} on "
                    f"{holder.get('host', '?')}); wait for it to finish, or remove {self.path} if it is gone"
                ) from None
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self.held = True
            return self
        raise RunLockedError(f"cannot take the lock {self.path}")

    def __exit__(self, *exc):
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False
        return False
