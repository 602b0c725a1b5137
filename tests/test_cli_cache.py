"""The ``build``, ``cache`` and ``slice`` commands."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest

import wavetensor as wt
from wavetensor import _cache
from wavetensor.cli import main


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("WAVETENSOR_CACHE", str(folder))
    monkeypatch.setattr(_cache, "shipped_dir", lambda: None)
    return folder


def _json(capsys, argv, code=0):
    assert main(argv) == code
    return json.loads(capsys.readouterr().out)


def test_build_json_miss_then_hit(cache, capsys):
    argv = ["build", "--families", "haar,D6,D6", "--shape", "16x16", "--json"]
    first = _json(capsys, argv)
    T = wt.binding_tensor(("haar", "db3", "db3"), (16, 16), cache=False)
    assert first["families"] == ["haar", "db3", "db3"] and first["shape"] == [16, 16]
    assert first["nnz"] == T.nnz and first["branches"] == T.stats["branches"]
    assert first["entries"] == T.stats["entries"] and first["ops"] == T.stats["ops"]
    assert first["cache"]["status"] == "miss" and first["cache"]["computed"] == first["branches"]
    assert Path(first["cache"]["path"]).parent == cache
    second = _json(capsys, argv)
    assert second["cache"]["status"] == "hit" and second["cache"]["computed"] == 0
    assert second["nnz"] == first["nnz"] and second["cache"]["path"] == first["cache"]["path"]


def test_build_text_and_options(cache, capsys):
    assert main(["build", "-f", "db2", "--order", "3", "-s", "32", "--levels", "3",
                 "--mode", "continuous", "--materialise"]) == 0
    out = capsys.readouterr().out
    for word in ("nnz", "branches", "entries", "ops", "time", "cache file", "miss",
                 "materialising"):
        assert word in out
    T = wt.binding_tensor(("db2",) * 3, (32,), levels=3, mode="continuous", cache=False)
    assert f"nnz          {T.nnz}" in out
    data = _json(capsys, ["build", "-f", "haar,db2", "-s", "8x8", "--layout", "standard",
                          "--no-cache", "--json"])
    assert data["cache"]["status"] == "off" and data["layout"] == "standard"
    assert not list(cache.glob("*standard-haar_db2*"))
    data = _json(capsys, ["build", "-f", "haar,haar,haar", "-s", "6x4x4", "--json",
                          "--cache-dir", str(cache / "other")])
    assert Path(data["cache"]["path"]).parent == cache / "other"


@pytest.mark.parametrize("argv, message", [
    (["build", "-f", "haar,db3", "-s", "48"], "not a power of two"),
    (["build", "-f", "haar,db3", "-s", "8x16"], "must be square"),
    (["build", "-f", "haar,db3", "-s", "axb"], "not a grid shape"),
    (["build", "-f", "haar,db3", "-s", "8", "--order", "3"], "does not match"),
    (["build", "-f", "bior1.3,db3,db3", "-s", "8"], "not an orthogonal wavelet"),
    (["build", "-f", "haar,db3,db3", "-s", "8", "--levels", "9"], "out of range"),
    (["build", "-s", "8"], "--families"),
    (["cache", "bogus"], "invalid choice"),
])
def test_build_errors(cache, argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_cache_list_verify_clear(cache, capsys):
    assert _json(capsys, ["cache", "list", "--json"])["entries"] == []
    main(["build", "-f", "haar,db2,db2", "-s", "16", "--json"])
    main(["build", "-f", "db2,db2", "-s", "8x8", "--json"])
    capsys.readouterr()
    listing = _json(capsys, ["cache", "list", "--json"])
    assert listing["user_dir"] == str(cache) and len(listing["entries"]) == 2
    assert main(["cache", "list"]) == 0
    text = capsys.readouterr().out
    assert "2 entries" in text and "haar,db2,db2 16" in text
    report = _json(capsys, ["cache", "verify", "--json"])
    assert report["ok"] and [f["status"] for f in report["files"]] == ["ok", "ok"]
    bad = Path(listing["entries"][0]["path"])
    raw = bytearray(bad.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    bad.write_bytes(bytes(raw))
    report = _json(capsys, ["cache", "verify", "--json"], code=1)
    assert not report["ok"]
    assert [f["name"] for f in report["files"] if f["status"] == "bad"] == [bad.name]
    assert main(["cache", "verify"]) == 1
    assert f"bad user     {bad.name}" in capsys.readouterr().out
    cleared = _json(capsys, ["cache", "clear", "--json"])
    assert len(cleared["removed"]) >= 2
    assert _json(capsys, ["cache", "list", "--json"])["entries"] == []


def test_cache_commands_see_the_shipped_database(tmp_path, monkeypatch, capsys):
    if _cache.shipped_dir() is None:
        pytest.skip("no shipped tensor database")
    monkeypatch.setenv("WAVETENSOR_CACHE", str(tmp_path / "empty"))
    listing = _json(capsys, ["cache", "list", "--json"])
    assert listing["entries"] and {e["location"] for e in listing["entries"]} == {"shipped"}
    report = _json(capsys, ["cache", "verify", "--json"])
    assert report["ok"]
    assert _json(capsys, ["cache", "clear", "--json"])["removed"] == []
    assert len(_json(capsys, ["cache", "list", "--json"])["entries"]) == len(listing["entries"])
    assert _json(capsys, ["cache", "list", "--no-shipped", "--json"])["entries"] == []


def _png_size(path):
    raw = Path(path).read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", raw[16:24])


@pytest.mark.app
def test_slice_png(cache, tmp_path, capsys):
    pytest.importorskip("pyvista")
    out = tmp_path / "slice.png"
    data = _json(capsys, ["slice", "-f", "haar,db2,db2", "-s", "8x8", "--axis", "2",
                          "--index", "10", "--out", str(out), "--window", "400x320", "--json"])
    assert _png_size(out) == (400, 320)
    T = wt.binding_tensor(("haar", "db2", "db2"), (8, 8), cache=False)
    S = T.slice(2, 10)
    assert data["nnz"] == S.nnz and data["index"] == 10 and data["side"] == 64
    assert data["min"] == pytest.approx(S.data.min()) and data["max"] == pytest.approx(S.data.max())
    # default index, 1-D, order 2, linear scale
    out2 = tmp_path / "pair.png"
    assert main(["slice", "-f", "db2,db3", "-s", "16", "--scale", "linear", "-o", str(out2),
                 "--window", "300x300"]) == 0
    assert "wrote" in capsys.readouterr().out and _png_size(out2) == (300, 300)


@pytest.mark.app
def test_slice_3d(cache, tmp_path, capsys):
    pytest.importorskip("pyvista")
    out = tmp_path / "cloud.png"
    data = _json(capsys, ["slice", "-f", "haar,haar,haar", "-s", "16", "--3d", "-o", str(out),
                          "--max-points", "500", "--window", "320x320", "--json"])
    assert _png_size(out) == (320, 320)
    T = wt.binding_tensor(("haar",) * 3, (16,), cache=False)
    assert data["nnz"] == T.nnz and data["points"] == min(500, T.nnz)


@pytest.mark.parametrize("argv, message", [
    (["slice", "-f", "haar,haar,haar", "-s", "8", "--index", "8"], "out of range"),
    (["slice", "-f", "haar,haar,haar", "-s", "8", "--axis", "3"], "out of range"),
    (["slice", "-f", "haar,haar,haar,haar", "-s", "8"], "pictures need 2 or 3"),
    (["slice", "-f", "haar,haar", "-s", "8", "--3d"], "--3d needs three"),
    (["slice", "-f", "haar,haar,haar", "-s", "8", "--window", "10x10"], "between 64"),
])
def test_slice_errors(cache, tmp_path, argv, message, capsys):
    assert main([*argv, "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()
