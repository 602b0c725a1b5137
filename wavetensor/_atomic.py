"""Atomic file writes: the one helper every writer in the package uses.

A file is written to a temporary name in its destination folder, flushed and fsynced, and then
renamed over the destination, so a reader sees either the old file or the complete new one,
never a partial write, whatever happens to the writing process.

Files and folders end up with the permissions the process's umask gives ordinary files
(``0o666 & ~umask``, e.g. 0644 under umask 022) and folders (``0o777 & ~umask``, 0755),
not the private 0600 / 0700 that ``tempfile.mkstemp`` / ``mkdtemp`` create.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
import threading
from pathlib import Path

__all__ = ["atomic_write", "write_json", "save_figure", "json_default", "TMP_SUFFIX",
           "current_umask", "file_mode", "dir_mode", "make_temp_dir"]

#: Suffix of the temporary files :func:`atomic_write` makes (``.<name>.<random>.tmp``).
TMP_SUFFIX = ".tmp"
_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's umask, read without changing it where the system allows
    (``/proc/self/status`` on Linux); elsewhere set and restored at once."""
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8) & 0o777
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask & 0o777


def file_mode() -> int:
    """Permissions of a new ordinary file under the current umask (0644 under umask 022)."""
    return 0o666 & ~current_umask()


def dir_mode() -> int:
    """Permissions of a new folder under the current umask (0755 under umask 022)."""
    return 0o777 & ~current_umask()


def make_temp_dir(parent, prefix, suffix="") -> str:
    """``tempfile.mkdtemp`` in ``parent``, with the umask's folder permissions instead of
    0700 (for a staging folder renamed into place later)."""
    tmp = tempfile.mkdtemp(prefix=prefix, suffix=suffix, dir=parent)
    try:
        os.chmod(tmp, dir_mode())
    except OSError:
        os.rmdir(tmp)
        raise
    return tmp


@contextlib.contextmanager
def atomic_write(path, mode="wb", encoding=None):
    """Open a temporary file beside ``path``; on a clean exit rename it to ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was.  The
    file gets the umask's permissions (:func:`file_mode`), not mkstemp's 0600.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    try:
        with os.fdopen(fd, mode, encoding=encoding) as fh:
            if hasattr(os, "fchmod"):
                os.fchmod(fh.fileno(), file_mode())
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        if not hasattr(os, "fchmod"):
            os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)


def fsync_dir(folder):
    """Make a rename in ``folder`` durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def json_default(obj):
    """``json`` fallback for numpy scalars and arrays."""
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


def write_json(path, obj, indent=2):
    """Write ``obj`` as JSON to ``path`` atomically (NaN/inf refused); return ``str(path)``."""
    with atomic_write(path, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=indent, default=json_default, allow_nan=False)
        fh.write("\n")
    return str(path)


def save_figure(fig, path, **kwargs):
    """``fig.savefig`` through :func:`atomic_write` (the format from the file's suffix)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, **kwargs)
    return str(path)
