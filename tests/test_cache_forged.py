"""Forged cache entries (checksum recomputed) and crafted files: rejected, rebuilt, never used.

The checksum only detects accidental damage; a writer of the cache folder can recompute it
(issue 12).  Every variant here passes the checksum, so only the structural and numerical
checks of :mod:`wavetensor._entry_check` stand between it and the C kernels.  All variants run
in one child process (``python tests/test_cache_forged.py WORKDIR``): a segfault or SIGFPE
in a kernel then fails these tests instead of killing pytest.  For each variant the child
checks, in order: ``cache verify`` flags the file; ``binding_tensor`` warns (CacheWarning
naming the file), rebuilds and returns exactly the fresh tensor; the next call is a clean hit.
"""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

ONE_D = (("haar", "db2", "db3"), (16,), {})
TWO_D = (("haar", "db2", "db3"), (8, 8), {})
CONT = (("db2", "db3", "haar"), (16,), {"mode": "continuous"})


def _set(key, index, value):
    def change(a):
        arr = a[key].copy()
        arr[index] = value
        a[key] = arr
    return change


def _mul(key, index, factor):
    def change(a):
        arr = a[key].copy()
        arr[index] = arr[index] * factor
        a[key] = arr
    return change


def _astype(key, dtype):
    def change(a):
        a[key] = a[key].astype(dtype)
    return change


def _func(key, fn):
    def change(a):
        a[key] = fn(a[key].copy())
    return change


def _many(*changes):
    def change(a):
        for c in changes:
            c(a)
    return change


def _dup_entry(a):
    """Append a duplicate of the last branch's last entry (counted twice)."""
    a["branch/trans"] = np.concatenate([a["branch/trans"], a["branch/trans"][-1:]])
    a["branch/vals"] = np.concatenate([a["branch/vals"], a["branch/vals"][-1:]])
    off = a["branch/offsets"].copy()
    off[-1] += 1
    a["branch/offsets"] = off


def _swap_perm(a):
    p = a["combos/rperm"].copy()
    p[0] = p[0][::-1]
    a["combos/rperm"] = p


def _shuffle_blocks(a):
    b = a["combos/blocks"].copy()
    b[[0, 1]] = b[[1, 0]]
    a["combos/blocks"] = b


#: name -> (entry, change); every change keeps the checksum valid (it is recomputed).
FORGED = {
    "anchors_1e6": (ONE_D, _func("branch/anchors", lambda v: np.full_like(v, 10**6))),
    "anchor_minus1": (ONE_D, _set("branch/anchors", 0, -1)),
    "anchor_other_factor": (ONE_D, _func("branch/anchors", lambda v: (v + 1) % 3)),
    "rperm_99": (ONE_D, _set("combos/rperm", (0, 0), 99)),
    "rperm_minus99": (ONE_D, _set("combos/rperm", (0, 0), -99)),
    "rperm_not_permutation": (ONE_D, _set("combos/rperm", 3, 0)),
    "rperm_wrong_permutation": (ONE_D, _swap_perm),
    "rstart_1e9": (ONE_D, _set("combos/rstart", (0, 0), 10**9)),
    "rstart_plus1": (ONE_D, _func("combos/rstart", lambda v: v + 1)),
    "mult_0": (ONE_D, _set("combos/mult", (0, 0), 0)),
    "mult_minus1": (ONE_D, _set("combos/mult", (5, 1), -1)),
    "rbranch_minus5": (ONE_D, _set("combos/rbranch", 0, -5)),
    "rbranch_1e6": (ONE_D, _set("combos/rbranch", 0, 10**6)),
    "rbranch_other_branch": (ONE_D, _func("combos/rbranch", lambda v: (v + 1) % (v.max() + 1))),
    "vals5_times2": (ONE_D, _mul("branch/vals", 5, 2.0)),
    "vals_times_1.001": (ONE_D, _mul("branch/vals", slice(None), 1.001)),
    "vals_last_negated": (ONE_D, _mul("branch/vals", -1, -1.0)),
    "vals_nan": (ONE_D, _set("branch/vals", 0, np.nan)),
    "vals_inf": (ONE_D, _set("branch/vals", 3, np.inf)),
    "vals_float32": (ONE_D, _astype("branch/vals", np.float32)),
    "vals_2d": (ONE_D, _func("branch/vals", lambda v: v.reshape(-1, 1))),
    "vals_zero": (ONE_D, _set("branch/vals", 2, 0.0)),
    "duplicate_entry": (ONE_D, _dup_entry),
    "trans_m_by_5": (ONE_D, _func("branch/trans", lambda v: np.pad(v, ((0, 0), (0, 2))))),
    "trans_1e6": (ONE_D, _set("branch/trans", (0, 1), 10**6)),
    "trans_minus1": (ONE_D, _set("branch/trans", (0, 2), -1)),
    "trans_moved": (ONE_D, _func("branch/trans", lambda v: (v + np.array([0, 0, 1], np.int32))
                                 % 2)),
    "trans_int64": (ONE_D, _astype("branch/trans", np.int64)),
    "offsets_1e9": (ONE_D, _set("branch/offsets", 1, 10**9)),
    "offsets_short": (ONE_D, _set("branch/offsets", -1, 5)),
    "scales_40": (ONE_D, _set("branch/scales", (0, 0), 40)),
    "scales_zero": (ONE_D, _func("branch/scales", np.zeros_like)),
    "keys_level_99": (ONE_D, _set("branch/keys", (0, 2), 99)),
    "keys_family_7": (ONE_D, _set("branch/keys", (0, 0), 7)),
    "keys_kind_5": (ONE_D, _set("branch/keys", (1, 1), 5)),
    "key_offsets_wrong": (ONE_D, _set("branch/key_offsets", 1, 2)),
    "drop_1e9": (ONE_D, _func("table/drop", lambda v: np.array(1e9))),
    "n_1e6": (ONE_D, _func("table/n", lambda v: np.array(10**6, dtype=np.int64))),
    "blocks_1d_changed": (ONE_D, _set("levels/blocks_1d", (0, 3), 10**6)),
    "block_starts_1e6": (ONE_D, _set("levels/block_starts", 1, 10**6)),
    "combos_d_9": (ONE_D, _func("combos/d", lambda v: np.array(9, dtype=np.int64))),
    "blocks_shuffled": (ONE_D, _shuffle_blocks),
    "combos_truncated": (ONE_D, _func("combos/rbranch", lambda v: v[:-1])),
    "dropped_negative": (ONE_D, _set("branch/dropped", 0, -1.0)),
    "stats_nan": (ONE_D, _set("table/stats_values", 0, np.nan)),
    "object_array": (ONE_D, _func("table/mode", lambda v: np.array(["discrete"], dtype=object))),
    "cbranch_1e6_2d": (TWO_D, _set("combos/cbranch", 0, 10**6)),
    "cbranch_minus1_2d": (TWO_D, _set("combos/cbranch", 0, -1)),
    "cstart_1e9_2d": (TWO_D, _set("combos/cstart", (0, 1), 10**9)),
    "cperm_99_2d": (TWO_D, _set("combos/cperm", (2, 0), 99)),
    "mult_0_2d": (TWO_D, _set("combos/mult", (7, 2), 0)),
    "vals5_times2_2d": (TWO_D, _mul("branch/vals", 5, 2.0)),
    "vals5_times2_continuous": (CONT, _mul("branch/vals", 5, 2.0)),
    "factor_changed_continuous": (CONT, _func("table/factor", lambda v: np.array(float(v) * 2))),
    "two_changes": (ONE_D, _many(_set("combos/rperm", (0, 0), 99), _mul("branch/vals", 1, 3.0))),
}

#: name -> raw crafted file at the entry path (checksum not recomputable: not even parseable).
CRAFTED = ["header_shape_2pow50", "header_dtype_object", "header_garbled", "header_fortran",
           "header_shape_short", "zero_bytes", "fifo", "dev_zero", "directory", "not_a_zip"]


# ---------------------------------------------------------------------------------------
# The child process
# ---------------------------------------------------------------------------------------
def _rewrite(path, change):
    from wavetensor import _cache

    arrays = _cache._read_arrays(path)
    arrays = {k: np.array(v) for k, v in arrays.items()}
    change(arrays)
    arrays["meta/checksum"] = np.array(_cache.checksum(arrays))
    with zipfile.ZipFile(path, "w") as zf:
        for key, value in sorted(arrays.items()):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(value), allow_pickle=True)
            zf.writestr(key + ".npy", buf.getvalue())


def _patch_header(path, member, old, new):
    """Replace text in one stored member's .npy header (same length, so the zip stays whole)."""
    assert len(old) == len(new)
    raw = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(member)
    start = info.header_offset
    pos = raw.index(old, start)
    assert pos < start + 30 + len(member) + 256
    raw[pos:pos + len(old)] = new
    path.write_bytes(bytes(raw))


def _header_text(path, member):
    with zipfile.ZipFile(path) as zf, zf.open(member) as fh:
        np.lib.format.read_magic(fh)
        hlen = int.from_bytes(fh.read(2), "little")
        return fh.read(hlen)


def _craft(name, path):
    member = "branch/vals.npy"
    header = _header_text(path, member)
    if name == "header_shape_2pow50":
        shape = header[header.index(b"("): header.index(b")") + 1]
        text = header.rstrip(b" \n").replace(shape, b"(1125899906842624,)")
        _patch_header(path, member, header, text.ljust(len(header) - 1) + b"\n")
    elif name == "header_dtype_object":
        _patch_header(path, member, b"'<f8'", b"'|O' ")
    elif name == "header_garbled":
        _patch_header(path, member, b"'shape': (", b"'shape':((")
    elif name == "header_fortran":
        _patch_header(path, "branch/trans.npy", b"False", b"True ")
    elif name == "header_shape_short":
        shape = header[header.index(b"(") + 1: header.index(b",)")]
        _patch_header(path, member, b"(" + shape + b",)", b"(" + b"1".rjust(len(shape)) + b",)")
    elif name == "zero_bytes":
        path.write_bytes(b"")
    elif name == "fifo":
        path.unlink()
        os.mkfifo(path)
    elif name == "dev_zero":
        path.unlink()
        path.symlink_to("/dev/zero")
    elif name == "directory":
        path.unlink()
        path.mkdir()
    elif name == "not_a_zip":
        path.write_bytes(b"PK\x03\x04" + b"\xff" * 200)
    else:  # pragma: no cover
        raise KeyError(name)


def _same(a, b):
    return (np.array_equal(a.coords, b.coords) and np.array_equal(a.data, b.data)
            and a.data.dtype == b.data.dtype)


def _run_case(name, entry, forge, workdir):
    import shutil

    import wavetensor as wt
    from wavetensor import _cache

    fams, shape, kw = entry
    folder = workdir / name
    shutil.rmtree(folder, ignore_errors=True)
    os.environ["WAVETENSOR_CACHE"] = str(folder)
    T = wt.binding_tensor(fams, shape, **kw)
    path = Path(T.cache_info["path"])
    forge(path)
    result = {"name": name}
    report = [r for r in _cache.verify(shipped=False) if r["name"] == path.name]
    result["verify"] = report[0]["status"] if report else "missing"
    result["verify_message"] = report[0]["message"] if report else ""
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        U = wt.binding_tensor(fams, shape, **kw)
    msgs = [str(w.message) for w in rec if issubclass(w.category, _cache.CacheWarning)]
    result["warned"] = any(str(path) in m for m in msgs)
    result["warning"] = msgs[0] if msgs else ""
    result["status"] = U.cache_info["status"]
    result["correct"] = _same(U, wt.binding_tensor(fams, shape, cache=False, **kw))
    if path.is_dir():
        result["rebuilt"] = U.cache_info["status"] == "memory"   # cannot replace a folder
    else:
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            V = wt.binding_tensor(fams, shape, **kw)
        result["rebuilt"] = V.cache_info["status"] == "hit" and not rec and _same(V, U)
    return result


def _child(workdir):
    workdir = Path(workdir)
    from wavetensor import _cache

    _cache.shipped_dir = lambda: None
    results = []
    for name, (entry, change) in FORGED.items():
        results.append(_run_case(name, entry, lambda p, c=change: _rewrite(p, c), workdir))
        print(json.dumps(results[-1]), flush=True)
    for name in CRAFTED:
        results.append(_run_case(name, ONE_D, lambda p, n=name: _craft(n, p), workdir))
        print(json.dumps(results[-1]), flush=True)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    work = tmp_path_factory.mktemp("forged")
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), str(work)],
                          capture_output=True, text=True, timeout=600)
    rows = {}
    for line in proc.stdout.splitlines():
        if line.startswith("{"):
            row = json.loads(line)
            rows[row["name"]] = row
    return proc.returncode, rows, proc.stderr[-3000:]


def test_enough_variants():
    assert len(FORGED) >= 30 and len(CRAFTED) >= 8


@pytest.mark.parametrize("name", list(FORGED) + CRAFTED)
def test_forged_entry_is_rejected_and_rebuilt(outcomes, name):
    code, rows, stderr = outcomes
    assert code == 0, f"the child process died (exit {code}; a negative code is a signal)" \
                      f"{' during ' + name if name not in rows else ''}:\n{stderr}"
    row = rows[name]
    assert row["verify"] == "bad", row
    assert row["warned"], row
    assert row["status"] in ("miss", "memory"), row
    assert row["correct"], row
    assert row["rebuilt"], row


if __name__ == "__main__":
    _child(sys.argv[1])
