"""Forged cache entries (checksum recomputed) and crafted files: rejected, rebuilt, never used.

The checksum only detects accidental damage; a writer of the cache folder can recompute it
(issue 12).  Every variant here passes the checksum, so only the structural and numerical
checks of :mod:`wavetensor._entry_check` stand between it and the C kernels.  Periodic entries
and interval entries (``boundary="interval"``: explicit branches, issue 20) get the same
variants: 1-D and 2-D, mixed families (haar,db3,db3 and db2,db3,db3) and a cube map.  The
variants run in child processes (``python tests/test_cache_forged.py WORKDIR [SET ...]``): a
segfault or SIGFPE in a kernel then fails these tests instead of killing pytest, is counted,
and the next child carries on after the variant that crashed.  For each variant the child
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
# Interval entries (every branch explicit: anchor -1, all translations tabulated).
I_ONE_D = (("haar", "db3", "db3"), (16,), {"boundary": "interval"})
I_ONE_D_MIX = (("db2", "db3", "db3"), (16,), {"boundary": "interval"})
I_TWO_D = (("haar", "db3", "db3"), (8, 8), {"boundary": "interval"})
I_CUBE = (("db2", "db3", "db3"), (6, 8, 8), {"boundary": "interval"})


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


def _largest_branch(a):
    return int(np.argmax(np.diff(a["branch/offsets"])))


def _empty_branch(a):
    """Remove every entry of the largest branch (its offsets then enclose nothing)."""
    off = a["branch/offsets"].copy()
    b = _largest_branch(a)
    lo, hi = int(off[b]), int(off[b + 1])
    keep = np.r_[0:lo, hi:a["branch/vals"].size]
    a["branch/trans"] = a["branch/trans"][keep]
    a["branch/vals"] = a["branch/vals"][keep]
    off[b + 1:] -= hi - lo
    a["branch/offsets"] = off


def _negate_branch(a):
    off = a["branch/offsets"]
    b = _largest_branch(a)
    vals = a["branch/vals"].copy()
    vals[off[b]:off[b + 1]] *= -1.0
    a["branch/vals"] = vals


def _shift_trans(a):
    """Move the largest branch's entries one translation along a non-anchor factor, modulo
    the factor's translation count: every index stays in range and no tuple repeats."""
    off, b = a["branch/offsets"], _largest_branch(a)
    count = int(a["table/n"]) >> a["branch/scales"][b].astype(np.int64)
    anchor = int(a["branch/anchors"][b])
    if anchor >= 0:
        count[anchor] = 0                   # a sliding branch's anchor stays at 0
    q = int(np.argmax(count))
    trans = a["branch/trans"].copy()
    trans[off[b]:off[b + 1], q] = (trans[off[b]:off[b + 1], q] + 1) % count[q]
    a["branch/trans"] = trans


def _swap_values(a):
    """Swap the largest branch's largest value with the first one clearly unlike it
    (translations kept: the values sit at each other's positions)."""
    off, b = a["branch/offsets"], _largest_branch(a)
    vals = a["branch/vals"].copy()
    seg = vals[off[b]:off[b + 1]]
    i = int(np.argmax(np.abs(seg)))
    j = int(np.flatnonzero(np.abs(seg - seg[i]) > 0.5 * abs(seg[i]))[0])
    seg[[i, j]] = seg[[j, i]]
    a["branch/vals"] = vals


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
    # issue 20: the variants that got through on interval entries, for both bases
    "mult_1e9": (ONE_D, _set("combos/mult", (0, 0), 10**9)),
    "rstart_minus1": (ONE_D, _set("combos/rstart", (3, 1), -1)),
    "mult_1e9_2d": (TWO_D, _set("combos/mult", (3, 0), 10**9)),
    "rstart_1e9_2d": (TWO_D, _set("combos/rstart", (1, 2), 10**9)),
    "cstart_plus1_2d": (TWO_D, _func("combos/cstart", lambda v: v + 1)),
    "cbranch_other_branch_2d": (TWO_D, _func("combos/cbranch",
                                             lambda v: (v + 1) % (v.max() + 1))),
    "cperm_wrong_permutation_2d": (TWO_D, _func("combos/cperm", lambda v: v[:, ::-1].copy())),
    "vals_all_times2": (ONE_D, _mul("branch/vals", slice(None), 2.0)),
    "vals_all_negated": (ONE_D, _mul("branch/vals", slice(None), -1.0)),
    "branch_negated": (ONE_D, _negate_branch),
    "branch_emptied": (ONE_D, _empty_branch),
    "branch_emptied_2d": (TWO_D, _empty_branch),
    "trans_shifted": (ONE_D, _shift_trans),
    "trans_shifted_2d": (TWO_D, _shift_trans),
    "values_swapped": (ONE_D, _swap_values),
}

#: Variants that only make sense for an entry with column branches (2-D, cube map).
_TWO_D_ONLY = {name for name, (entry, _) in FORGED.items() if entry is TWO_D}

#: Interval analogues where the periodic change would leave an interval entry unchanged.
_INTERVAL_REPLACE = {
    # interval branches are already anchored at -1: claim a sliding anchor instead
    "anchor_minus1": ("anchor_0", _set("branch/anchors", 0, 0)),
}


def _tag(entry):
    fams, shape, _ = entry
    return f"interval-{'x'.join(map(str, shape))}-{'_'.join(fams)}"


def _interval_variants(entries, names=None):
    """``(name, entry, change)`` for the periodic variants on each of the interval ``entries``.

    ``names`` restricts the variants; 2-D-only variants go to the 2-D and cube entries only;
    continuous ones (no continuous interval tensors exist) run on a discrete entry.
    """
    out = []
    for entry in entries:
        for name, (_, change) in FORGED.items():
            if names is not None and name not in names:
                continue
            if name in _TWO_D_ONLY and len(entry[1]) == 1:
                continue
            name, change = _INTERVAL_REPLACE.get(name, (name, change))
            out.append((f"{_tag(entry)}/{name}", entry, change))
    return out


def _interval_analogues():
    """Every periodic variant once, on the interval analogue of its entry (1-D haar,db3,db3;
    2-D haar,db3,db3 for the 2-D ones; the continuous ones on the discrete 1-D entry)."""
    out = []
    for name, (entry, change) in FORGED.items():
        target = I_TWO_D if entry is TWO_D else I_ONE_D
        name, change = _INTERVAL_REPLACE.get(name, (name, change))
        out.append((f"{_tag(target)}/{name}", target, change))
    return out


#: The issue-20 variants (and the value identity's targets) on the mixed 1-D entry.
_CORE = ["vals5_times2", "vals_times_1.001", "vals_last_negated", "vals_all_times2",
         "vals_all_negated", "branch_negated", "branch_emptied", "branch_emptied_2d",
         "trans_shifted", "trans_shifted_2d", "trans_moved", "values_swapped", "duplicate_entry",
         "rstart_1e9", "rstart_1e9_2d", "mult_1e9", "mult_1e9_2d", "cstart_1e9_2d",
         "cbranch_other_branch_2d", "rbranch_other_branch", "rperm_wrong_permutation",
         "cperm_wrong_permutation_2d", "anchor_minus1"]
#: ... and on the cube map (a few: each cube case costs about as much as four 1-D ones).
_CORE_CUBE = ["vals5_times2", "vals_all_negated", "branch_emptied_2d", "trans_shifted_2d",
              "rstart_1e9_2d", "mult_1e9_2d", "cstart_1e9_2d", "cbranch_other_branch_2d"]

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


#: Variant sets, each a list of ``(name, entry, change)``; ``change`` is a function of the
#: arrays (checksum recomputed) or the name of a crafted file.
SETS = {
    "periodic": [(name, entry, change) for name, (entry, change) in FORGED.items()]
    + [(name, ONE_D, name) for name in CRAFTED],
    # every periodic variant on the interval analogue of its entry, and the issue-20
    # variants on the mixed 1-D entry and the cube map
    "interval": _interval_analogues() + _interval_variants([I_ONE_D_MIX], set(_CORE))
    + _interval_variants([I_CUBE], set(_CORE_CUBE)),
    # exhaustive: every variant on every interval entry, and the crafted files
    "interval-all": _interval_variants([I_ONE_D, I_ONE_D_MIX, I_TWO_D, I_CUBE])
    + [(f"interval-16-haar_db3_db3/{name}", I_ONE_D, name) for name in CRAFTED],
}
#: What ``python tests/test_cache_forged.py WORKDIR`` runs (tools/bad_inputs.py uses it).
DEFAULT_SETS = ("periodic", "interval")


def _boundary(entry):
    return entry[2].get("boundary", "periodic")


def _child(workdir, set_name, start):
    workdir = Path(workdir)
    from wavetensor import _cache

    _cache.shipped_dir = lambda: None
    for name, entry, change in SETS[set_name][start:]:
        print("#start " + name, flush=True)
        if isinstance(change, str):
            forge = lambda p, n=change: _craft(n, p)       # noqa: E731
        else:
            forge = lambda p, c=change: _rewrite(p, c)     # noqa: E731
        row = _run_case(name.replace("/", "_"), entry, forge, workdir)
        row.update(name=name, boundary=_boundary(entry), signal=0)
        print(json.dumps(row), flush=True)


def run_sets(workdir, sets=DEFAULT_SETS, timeout=900):
    """Run the variant sets in child processes; a list of result rows, one per variant.

    A child killed by a signal (or exiting abnormally) is recorded for the variant it was
    running (``signal`` = its exit code, everything else failed) and a new child resumes
    after it, so every variant gets a row and crashes are counted, not just the first.
    """
    rows = []
    for set_name in sets:
        total, start = len(SETS[set_name]), 0
        while start < total:
            proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--child",
                                   str(workdir), set_name, str(start)],
                                  capture_output=True, text=True, timeout=timeout)
            current = None
            for line in proc.stdout.splitlines():
                if line.startswith("#start "):
                    current = line[len("#start "):]
                elif line.startswith("{"):
                    rows.append(json.loads(line))
                    current = None
                    start += 1
            if proc.returncode == 0:
                break
            name, entry, _ = SETS[set_name][start]
            if current is not None and current != name:   # pragma: no cover - defensive
                raise RuntimeError(f"child crashed in {current}, expected {name}")
            rows.append({"name": name, "boundary": _boundary(entry), "signal": proc.returncode,
                         "verify": "crashed", "verify_message": proc.stderr[-500:],
                         "warned": False, "warning": f"child exited with {proc.returncode}",
                         "status": "crashed", "correct": False, "rebuilt": False})
            start += 1
    return rows


def summary(rows):
    """Counts per boundary: variants, silently used (no report or a wrong result), signals,
    and reported-rebuilt-never-used (the expected outcome)."""
    out = {}
    for r in rows:
        c = out.setdefault(r["boundary"], {"variants": 0, "silently_used": 0, "signals": 0,
                                           "reported": 0})
        c["variants"] += 1
        if r["signal"]:
            c["signals"] += 1
        elif not (r["verify"] == "bad" and r["warned"] and r["correct"]
                  and r["status"] in ("miss", "memory")):
            c["silently_used"] += 1
        elif r["rebuilt"]:
            c["reported"] += 1
    return out


def _outcomes(tmp_path_factory, sets):
    rows = run_sets(tmp_path_factory.mktemp("forged"), sets)
    return {r["name"]: r for r in rows}


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    return _outcomes(tmp_path_factory, ("periodic",))


@pytest.fixture(scope="module")
def interval_outcomes(tmp_path_factory):
    return _outcomes(tmp_path_factory, ("interval",))


@pytest.fixture(scope="module")
def interval_all_outcomes(tmp_path_factory):
    return _outcomes(tmp_path_factory, ("interval-all",))


def test_enough_variants():
    assert len(FORGED) >= 30 and len(CRAFTED) >= 8
    assert len(SETS["interval"]) >= len(FORGED) + 20
    assert len(SETS["interval-all"]) >= 3 * len(FORGED)


def _assert_rejected(rows, name):
    row = rows[name]
    assert not row["signal"], f"the child died during {name} (exit {row['signal']}; a " \
                              f"negative code is a signal):\n{row['verify_message']}"
    assert row["verify"] == "bad", row
    assert row["warned"], row
    assert row["status"] in ("miss", "memory"), row
    assert row["correct"], row
    assert row["rebuilt"], row


@pytest.mark.parametrize("name", [name for name, _, _ in SETS["periodic"]])
def test_forged_entry_is_rejected_and_rebuilt(outcomes, name):
    _assert_rejected(outcomes, name)


@pytest.mark.parametrize("name", [name for name, _, _ in SETS["interval"]])
def test_forged_interval_entry_is_rejected_and_rebuilt(interval_outcomes, name):
    """Interval entries get every check periodic ones have (issue 20)."""
    _assert_rejected(interval_outcomes, name)


@pytest.mark.slow
def test_every_forged_interval_variant_is_rejected(interval_all_outcomes):
    """Every variant on every interval entry (1-D, 2-D, cube, mixed families): 0 signals,
    0 silently used."""
    counts = summary(interval_all_outcomes.values())["interval"]
    bad = {name: r for name, r in interval_all_outcomes.items()
           if r["signal"] or not (r["verify"] == "bad" and r["warned"] and r["correct"]
                                  and r["status"] in ("miss", "memory") and r["rebuilt"])}
    assert counts["signals"] == 0 and counts["silently_used"] == 0 and not bad, (counts, bad)
    assert counts["reported"] == counts["variants"] == len(SETS["interval-all"])


def test_fresh_interval_entry_is_a_clean_hit(tmp_path, monkeypatch):
    """A genuine interval entry passes every check: a hit with no warning, from the file
    (not the in-process memo) and from the memo, which keeps the boundary."""
    import wavetensor as wt
    from wavetensor import _cache, _tensor

    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    for fams, shape, kw in (I_ONE_D, I_ONE_D_MIX, I_TWO_D, I_CUBE):
        T = wt.binding_tensor(fams, shape, cache_dir=tmp_path, **kw)
        assert T.cache_info["status"] == "miss"
        for reset in (True, False):
            if reset:
                _tensor._MEMO.clear()
                _cache._VERIFIED.clear()
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                U = wt.binding_tensor(fams, shape, cache_dir=tmp_path, **kw)
            assert U.cache_info["status"] == "hit" and U.boundary == "interval"
            assert getattr(U, "from_memory", False) is not reset
            assert _same(U, T)


def test_interval_value_check_is_exact_to_round_off(tmp_path, monkeypatch):
    """The interval identity holds for a genuine entry with a margin (its bound is float
    round-off plus the pruning threshold, docs/cache.md) and fails for a change of one value
    by 1e-8 relative to the entry's largest value: far above round-off, far below any
    tolerance a user would notice."""
    import wavetensor as wt
    from wavetensor import _cache
    from wavetensor._entry_check import check_entry

    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    fams, shape, kw = I_CUBE
    T = wt.binding_tensor(fams, shape, cache_dir=tmp_path, **kw)
    arrays = {k: np.array(v) for k, v in _cache._read_arrays(T.cache_info["path"]).items()}
    params = json.loads(str(arrays["meta/params"]))
    for seed in range(5):
        check_entry(arrays, params, seed=seed)
    vals = arrays["branch/vals"]
    e = int(np.argmax(np.abs(vals)))
    forged = dict(arrays, **{"branch/vals": vals.copy()})
    forged["branch/vals"][e] += 1e-8 * abs(vals[e])
    with pytest.raises(ValueError, match="randomised consistency check"):
        check_entry(forged, params, seed=0)


if __name__ == "__main__":
    if sys.argv[1] == "--child":
        _child(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        result = run_sets(sys.argv[1], tuple(sys.argv[2:]) or DEFAULT_SETS)
        for r in result:
            print(json.dumps(r), flush=True)
        print("# " + json.dumps(summary(result)), flush=True)
        sys.exit(1 if any(r["signal"] for r in result) else 0)
