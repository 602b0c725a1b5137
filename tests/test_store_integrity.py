"""Store integrity (format 2): damage to a store is detected when it is read, by
``wavetensor store verify`` and by a ``precompute`` rerun, which repairs it.

On a tiny store (121 vertices, 4 chunks), each tampering case (a deleted chunk file, a flipped
byte in a V chunk, two swapped chunk files, swapped markers, an edited ``settings.n``, every
marker deleted) is a :class:`StoreDamageError` naming the chunk (or the settings) and the fix
from ``relight_store``, one ``bad`` line per chunk and exit code 1 from ``store verify``, and a
rerun of the same ``precompute_store`` call recomputes what is damaged; the relit radiance is
then equal to the undamaged store's bit for bit (``np.array_equal``: the recomputation is
deterministic and the relighting reads the same bytes).
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from wavetensor.cli import main

pytestmark = pytest.mark.app

pytest.importorskip("trimesh")
pytest.importorskip("zarr")

from wavetensor.relight import (  # noqa: E402
    StoreDamageError,
    open_store,
    precompute_store,
    relight_store,
    verify_store,
)
from wavetensor.relight._store import FORMAT_VERSION, _meta_digest  # noqa: E402

#: 121 vertices in 4 chunks of 40 (the last one of 1 vertex) at n = 8.
KW = dict(scene="knot", size=4, n=8, families=[["haar", "db3", "db3"]], boundary="interval",
          v_budget=16, t_budget=16, chunk=40, progress=False, workers=0)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """The undamaged store, its digest and its relit radiance."""
    root = tmp_path_factory.mktemp("integrity")
    path = str(root / "pristine")
    doc = precompute_store(path, **KW)
    return path, doc["digest"], _relit(path, root / "pristine_out")


def _relit(path, out):
    doc = relight_store(path, "sky", l_budget=[8], out=str(out), progress=False)
    return np.load(os.path.join(out, doc["results"][0]["radiance"]))


def _chunk_file(path, factor, node, what, i):
    return os.path.join(path, factor, node, what, "c", str(i), "0")


def _delete_chunk_file(path):
    os.remove(_chunk_file(path, "T", "db3-interval", "values", 2))
    return [2]


def _flip_byte(path):
    f = _chunk_file(path, "V", "haar", "values", 1)
    data = bytearray(Path(f).read_bytes())
    data[len(data) // 2] ^= 0x01
    Path(f).write_bytes(bytes(data))
    return [1]


def _swap_chunk_files(path):
    a, b = (_chunk_file(path, "V", "haar", "indices", i) for i in (0, 1))
    os.rename(a, a + ".x")
    os.rename(b, a)
    os.rename(a + ".x", b)
    return [0, 1]


def _swap_markers(path):
    a, b = (os.path.join(path, "chunks_done", f"{i:06d}.json") for i in (1, 2))
    os.rename(a, a + ".x")
    os.rename(b, a)
    os.rename(a + ".x", b)
    return [1, 2]


def _edit_settings_n(path):
    f = os.path.join(path, "zarr.json")
    doc = json.loads(Path(f).read_text())
    doc["attributes"]["wavetensor"]["settings"]["n"] = 16
    with open(f, "w") as fh:
        json.dump(doc, fh)
    return None                                         # the settings, not a chunk


def _delete_markers(path):
    shutil.rmtree(os.path.join(path, "chunks_done"))
    return [0, 1, 2, 3]


CASES = {"deleted chunk file": _delete_chunk_file, "flipped byte in a V chunk": _flip_byte,
         "swapped chunk files": _swap_chunk_files, "swapped markers": _swap_markers,
         "edited settings.n": _edit_settings_n, "every marker deleted": _delete_markers}


def test_clean_store_verifies(pristine, capsys):
    path, _, _ = pristine
    doc = verify_store(path)
    assert doc["ok"] and doc["verified"] == doc["chunks"] == 4 and doc["problems"] == []
    assert open_store(path).verify() == 4
    assert main(["store", "verify", path]) == 0
    assert "settings and all 4 chunks verified" in capsys.readouterr().out
    assert main(["store", "verify", path, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ok"] is True


@pytest.mark.parametrize("case", list(CASES))
def test_damage_is_detected_and_repaired(pristine, tmp_path, capsys, case):
    path0, digest, relit = pristine
    path = str(tmp_path / "store")
    shutil.copytree(path0, path)
    bad = CASES[case](path)

    # relighting: a clear error naming the chunk (or the settings) and the fix, never zeros
    with pytest.raises(StoreDamageError) as info:
        relight_store(path, "sky", l_budget=[8], progress=False)
    msg = str(info.value)
    assert "rerun 'wavetensor precompute' with the arguments the store was made with" in msg
    if bad is None:
        assert "its settings were edited" in msg
    elif case == "every marker deleted":
        assert "has no chunk markers" in msg
    else:
        assert f"chunk {bad[0]} (vertices {40 * bad[0]}:" in msg and "is damaged" in msg

    # store verify: one line per bad chunk (or the settings), exit code 1
    assert main(["store", "verify", path]) == 1
    lines = capsys.readouterr().out.splitlines()
    flagged = [ln for ln in lines if ln.startswith("bad ")]
    if bad is None:
        assert len(flagged) == 1 and flagged[0].startswith("bad settings:")
    else:
        assert [int(ln.split()[2]) for ln in flagged] == bad
        assert lines[-1].startswith(f"{4 - len(bad)} of 4 chunks verified")
    doc = verify_store(path)
    assert not doc["ok"] and "rerun 'wavetensor precompute'" in doc["fix"]

    # a rerun of the same call repairs it; the relit radiance is the original, bit for bit
    again = precompute_store(path, **KW)
    if bad is None:
        assert again["settings_repaired"] and again["computed_chunks"] == 0
    elif case == "every marker deleted":
        assert again["computed_chunks"] == 4 and again["repaired_chunks"] == 0
    else:
        assert again["repaired_chunks"] == again["computed_chunks"] == len(bad)
        assert [d["chunk"] for d in again["damaged"]] == bad
    assert again["digest"] == digest
    assert verify_store(path)["ok"]
    assert np.array_equal(_relit(path, tmp_path / "out"), relit)
    second = precompute_store(path, **KW)                 # nothing left to repair
    assert second["computed_chunks"] == 0 and second["repaired_chunks"] == 0


def test_cli_reports_damage_and_the_repair(pristine, tmp_path, capsys):
    path = str(tmp_path / "cli")
    shutil.copytree(pristine[0], path)
    _flip_byte(path)
    assert main(["relight", "--store", path, "--l-budget", "8", "--no-progress",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "chunk 1 (vertices 40:80) is damaged" in err and "Traceback" not in err
    argv = ["precompute", "--scene", "knot", "--size", "4", "--n", "8", "--families",
            "haar,db3,db3", "--v-budget", "16", "--t-budget", "16", "--chunk", "40",
            "--workers", "0", "--store", path, "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "1 computed, 1 of them damaged and recomputed, 3 already done" in out
    assert "repaired chunk 1: V/haar/values" in out
    assert main(["store", "verify", path]) == 0


def test_edited_settings_with_other_arguments_is_refused(pristine, tmp_path):
    path = str(tmp_path / "edited")
    shutil.copytree(pristine[0], path)
    _edit_settings_n(path)
    with pytest.raises(StoreDamageError, match=r"settings were edited .*t_budget: 17 here, 16 "):
        precompute_store(path, **dict(KW, t_budget=17))


@pytest.mark.parametrize("version", [1, 2])
def test_older_format_is_refused(pristine, tmp_path, version):
    """Format 2 (zstd chunks, no codec in the settings) and format 1 stores are refused by
    every reader and by a precompute rerun, with the fix: precompute again."""
    path = str(tmp_path / "old")
    shutil.copytree(pristine[0], path)
    f = os.path.join(path, "zarr.json")
    doc = json.loads(Path(f).read_text())
    meta = doc["attributes"]["wavetensor"]
    meta["format_version"] = version
    meta["settings"].pop("codec")
    meta["sha256"] = _meta_digest(meta)          # an intact old store, not an edited one
    with open(f, "w") as fh:
        json.dump(doc, fh)
    assert FORMAT_VERSION == 3
    want = f"format version {version}; this wavetensor reads format {FORMAT_VERSION}"
    for call in (lambda: open_store(path), lambda: verify_store(path),
                 lambda: precompute_store(path, **KW),
                 lambda: relight_store(path, "sky", l_budget=[8], progress=False)):
        with pytest.raises(ValueError, match=want) as info:
            call()
        assert "rerun 'wavetensor precompute' into a new --store folder" in str(info.value)
        assert "precompute it again" in str(info.value)
    assert main(["store", "verify", path]) == 2
