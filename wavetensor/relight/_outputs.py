"""Files the relighting jobs write: views as EXR (linear) and tone-mapped PNG, JSON documents."""
from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import socket
import stat
import time

from wavetensor._atomic import make_temp_dir, write_json

__all__ = ["write_view", "write_json", "staged_folder", "sweep_partials"]


#: The record a job leaves in its temporary folder: who owns it (see :func:`sweep_partials`).
OWNER_FILE = ".owner.json"
#: A temporary folder without an owner record (from a version before issue 20) is swept only
#: when nothing in it has changed for this long.
UNRECORDED_AGE_S = 24 * 3600


def _boot_id():
    try:
        with open("/proc/sys/kernel/random/boot_id", encoding="ascii") as fh:
            return fh.read().strip()
    except OSError:
        return None


def _start_ticks(pid):
    """Start time of process ``pid`` (clock ticks after boot, /proc), or None if unknown."""
    try:
        with open(f"/proc/{int(pid)}/stat", encoding="ascii", errors="replace") as fh:
            stat = fh.read()
        return int(stat.rsplit(")", 1)[1].split()[19])
    except (OSError, ValueError, IndexError):
        return None


def _owner_record():
    return {"pid": os.getpid(), "host": socket.gethostname(), "boot_id": _boot_id(),
            "start_ticks": _start_ticks(os.getpid()), "created": time.time()}


def _pid_alive(pid):
    if os.name == "nt":
        return True             # os.kill(pid, 0) would signal the process there: never sweep
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True             # another user's process (or an odd pid): leave it alone
    return True


def _owner_gone(folder, now):
    """Whether the job that made ``folder`` is certainly not running any more."""
    try:
        with open(os.path.join(folder, OWNER_FILE), encoding="utf-8") as fh:
            rec = json.load(fh)
        pid = int(rec["pid"])
    except FileNotFoundError:
        newest = max((os.lstat(os.path.join(r, x)).st_mtime for r, ds, fs in os.walk(folder)
                      for x in ds + fs), default=os.lstat(folder).st_mtime)
        return now - max(newest, os.lstat(folder).st_mtime) > UNRECORDED_AGE_S
    except (OSError, ValueError, KeyError, TypeError):
        return False            # unreadable record: not ours to judge
    if rec.get("host") != socket.gethostname():
        return False            # another machine's job on a shared folder: cannot tell
    if rec.get("boot_id") and _boot_id() and rec["boot_id"] != _boot_id():
        return True             # the machine rebooted since
    if not _pid_alive(pid):
        return True
    ticks = rec.get("start_ticks")
    now_ticks = _start_ticks(pid)
    return ticks is not None and now_ticks is not None and ticks != now_ticks   # pid reused


def sweep_partials(out):
    """Remove the stale temporary folders ``.<out>.*.partial`` of killed jobs for ``out``.

    The rule: a folder is stale when the owner recorded in it (``.owner.json``: pid, host,
    boot id and process start time, written by :func:`staged_folder` when it makes the
    folder) is certainly gone: same host and either the machine rebooted since, no process
    has that pid, or the process with that pid started at another time (the pid was
    reused).  Folders of live jobs, of other hosts, or with an unreadable record are kept; a
    folder with no record at all (a job of an older version) is removed only when nothing
    in it changed for 24 hours.  Returns the folders removed.
    """
    final = os.path.abspath(os.fspath(out))
    parent, base = os.path.split(final)
    removed = []
    try:
        names = os.listdir(parent)
    except OSError:
        return removed
    now = time.time()
    mine = re.compile(rf"\.{re.escape(base)}\.[a-z0-9_]{{8}}\.partial")  # tempfile.mkdtemp's names
    for name in names:
        if not mine.fullmatch(name):
            continue
        folder = os.path.join(parent, name)
        try:
            if not stat.S_ISDIR(os.lstat(folder).st_mode) or not _owner_gone(folder, now):
                continue
        except OSError:
            continue
        shutil.rmtree(folder, ignore_errors=True)
        if not os.path.exists(folder):
            removed.append(folder)
    return removed


@contextlib.contextmanager
def staged_folder(out):
    """Yield a temporary folder beside ``out``; on success its files move into ``out``.

    A job writes everything into the temporary folder; only when it finishes is that folder
    renamed to ``out`` (or, if ``out`` exists, its files moved in one by one with
    ``os.replace``).  A failed run removes the temporary folder and leaves ``out`` as it was.
    A killed run cannot: the next run for the same ``out`` removes the temporary folders
    whose owner is gone (:func:`sweep_partials`).  An empty ``out`` is refused (ValueError).
    """
    from wavetensor.relight._inputs import check_out

    final = os.path.abspath(check_out(out))
    if os.path.exists(final) and not os.path.isdir(final):
        raise ValueError(f"out = {os.fspath(out)!r} is a file; give a folder name")
    parent = os.path.dirname(final)
    os.makedirs(parent, exist_ok=True)
    sweep_partials(final)
    tmp = make_temp_dir(parent, prefix=f".{os.path.basename(final)}.", suffix=".partial")
    owner = os.path.join(tmp, OWNER_FILE)
    try:
        with open(owner, "w", encoding="utf-8") as fh:
            json.dump(_owner_record(), fh)
        yield tmp
        os.unlink(owner)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if not os.path.exists(final):
        os.rename(tmp, final)
        return
    for root, _, files in os.walk(tmp):
        dest = os.path.join(final, os.path.relpath(root, tmp))
        os.makedirs(dest, exist_ok=True)
        for name in files:
            os.replace(os.path.join(root, name), os.path.join(dest, name))
    shutil.rmtree(tmp, ignore_errors=True)


def write_view(folder, stem, img, rel_to=None, exposure=0.0):
    """``stem.exr`` (linear) and ``stem.png`` (tone-mapped, ``exposure`` stops) in ``folder``;
    returns the paths (relative to ``rel_to`` if given, e.g. the folder of metrics.json)."""
    from wavetensor.relight._envmap import write_image

    exr = os.path.join(folder, stem + ".exr")
    png = os.path.join(folder, stem + ".png")
    write_image(exr, img)
    write_image(png, img, exposure=exposure)
    if rel_to is not None:
        exr, png = os.path.relpath(exr, rel_to), os.path.relpath(png, rel_to)
    return {"exr": exr, "png": png}
