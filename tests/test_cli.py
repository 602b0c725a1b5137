"""The command line: ``wavetensor --help``, ``--version``, ``families`` and error handling."""
from __future__ import annotations

import json
import subprocess
import sys
import types

import pytest

import wavetensor as wt
from wavetensor import cli as _cli
from wavetensor.cli import main


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"wavetensor {wt.__version__}"


def test_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "usage: wavetensor" in out
    for name in _cli.COMMANDS:
        assert name in out
    assert "families" in _cli.COMMANDS


@pytest.mark.parametrize("name", _cli.COMMANDS)
def test_every_command_has_help(name, capsys):
    assert main([name, "--help"]) == 0
    assert f"usage: wavetensor {name}" in capsys.readouterr().out


def test_no_command_is_an_error(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert "a command is required" in err and "families" in err


@pytest.mark.parametrize("argv, message", [
    (["bogus"], "invalid choice: 'bogus'"),
    (["--bogus"], "unrecognized arguments: --bogus"),
    (["families", "--bogus"], "unrecognized arguments: --bogus"),
    (["families", "--n", "48"], "argument --n: 48 is not a power of two"),
    (["families", "--n", "x"], "argument --n: 'x' is not an integer"),
    (["families", "bior1.3"], "not an orthogonal wavelet"),
    (["families", "foo"], "unknown wavelet family 'foo'"),
])
def test_errors_go_to_stderr_with_exit_code_2(argv, message, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert "Traceback" not in captured.err
    assert captured.out == ""


def test_families_table(capsys):
    assert main(["families"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:4] == ["family", "aliases", "length", "vanishing"]
    names = [line.split()[0] for line in lines[2:]]
    assert names == wt.families()
    db3 = next(line.split() for line in lines[2:] if line.startswith("db3 "))
    assert db3[1:4] == ["D6", "6", "3"]
    assert float(db3[4]) <= 1e-14


def test_families_json(capsys):
    assert main(["families", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n"] == 64
    rows = {row["name"]: row for row in doc["families"]}
    assert list(rows) == wt.families()
    for name, row in rows.items():
        fam = wt.get_family(name)
        assert row["aliases"] == list(fam.aliases)
        assert row["filter_length"] == fam.filter_length
        assert row["vanishing_moments"] == fam.vanishing_moments
        assert 0 <= row["defect"] <= 1e-14
        assert row["published_defect"] == fam.published_defect
    assert rows["sym3"]["published_defect"] > 1e-12
    assert rows["db3"]["aliases"] == ["D6"]


def test_families_selection_and_grid(capsys):
    assert main(["families", "D6", "sym5", "db3", "--n", "16", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n"] == 16
    assert [row["name"] for row in doc["families"]] == ["db3", "sym5"]


def test_register_contract_is_enforced(monkeypatch):
    """A command module that forgets ``func`` (or its parser) is an error, not skipped."""
    lazy = types.ModuleType("wavetensor.cli._lazy")
    lazy.register = lambda subparsers: subparsers.add_parser("lazy")
    monkeypatch.setitem(sys.modules, "wavetensor.cli._lazy", lazy)
    original = list(_cli.COMMANDS)
    monkeypatch.setattr(_cli, "COMMANDS", original + ["lazy"])
    with pytest.raises(RuntimeError, match="did not set func"):
        _cli.build_parser()
    lazy.register = lambda subparsers: None
    with pytest.raises(RuntimeError, match="did not add a 'lazy' parser"):
        _cli.build_parser()
    monkeypatch.setattr(_cli, "COMMANDS", original + ["missing"])
    with pytest.raises(ImportError):
        _cli.build_parser()


def test_command_errors_are_reported_without_traceback(monkeypatch, capsys):
    def register(subparsers):
        parser = subparsers.add_parser("boom")
        parser.add_argument("kind")
        parser.set_defaults(func=run)
        return parser

    def run(args):
        if args.kind == "user":
            raise _cli.CommandError("the cache is locked")
        if args.kind == "value":
            raise ValueError("bad value")
        if args.kind == "code":
            return 3
        raise ZeroDivisionError("oops")

    boom = types.ModuleType("wavetensor.cli._boom")
    boom.register = register
    monkeypatch.setitem(sys.modules, "wavetensor.cli._boom", boom)
    monkeypatch.setattr(_cli, "COMMANDS", _cli.COMMANDS + ["boom"])
    monkeypatch.delenv("WAVETENSOR_DEBUG", raising=False)
    assert main(["boom", "user"]) == 2
    assert capsys.readouterr().err.strip() == "wavetensor boom: error: the cache is locked"
    assert main(["boom", "value"]) == 2
    assert "wavetensor boom: error: bad value" in capsys.readouterr().err
    assert main(["boom", "bug"]) == 2
    err = capsys.readouterr().err
    assert "internal error: ZeroDivisionError: oops" in err and "Traceback" not in err
    assert main(["boom", "code"]) == 3
    monkeypatch.setenv("WAVETENSOR_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        main(["boom", "bug"])


def test_module_entry_point(tmp_path):
    # Run outside the checkout: `python -m` puts the working directory first on sys.path,
    # where the source tree (without compiled extensions) would shadow the installed package.
    proc = subprocess.run([sys.executable, "-m", "wavetensor.cli", "--version"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"wavetensor {wt.__version__}"
