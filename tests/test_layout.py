"""The package layout of docs/design.md §8: layers, build lists, one version, thin commands, public docs.

* the core (``wavetensor/*.py``) imports neither ``wavetensor.relight`` nor ``wavetensor.cli``;
  ``relight`` never imports ``cli``: checked in fresh interpreters, one per module, so a
  circular import anywhere shows up as a failure of the module that starts it;
* every source file in the tree is named by a ``meson.build`` (nothing installed is missing);
* the version has one source and every copy agrees;
* command modules stay thin and benchmarks never import the command line;
* user-facing docs name only public paths.
"""
from __future__ import annotations

import importlib.metadata
import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
PKG = os.path.join(ROOT, "wavetensor")
#: A command module parses, calls one library function and prints: it stays short.
MAX_COMMAND_LINES = 150


def _modules(sub=""):
    folder = os.path.join(PKG, sub)
    prefix = "wavetensor" + ("." + sub.replace(os.sep, ".") if sub else "")
    out = []
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py") and name != "__main__.py":
            stem = name[:-3]
            out.append(prefix if stem == "__init__" else f"{prefix}.{stem}")
    return out


CORE = _modules()
RELIGHT = _modules("relight")
CLI = _modules("cli")

_PROBE = """
import importlib, sys
importlib.import_module(sys.argv[1])
print(' '.join(sorted(m for m in sys.modules if m.startswith('wavetensor'))))
"""


def _imported_by(modules):
    """For each module, the wavetensor modules loaded by importing it in a fresh interpreter
    (run outside the source tree, so the installed package is what is imported)."""
    procs = {m: subprocess.Popen([sys.executable, "-c", _PROBE, m], cwd=os.path.dirname(ROOT),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for m in modules}
    out = {}
    for m, p in procs.items():
        stdout, stderr = p.communicate(timeout=120)
        assert p.returncode == 0, f"importing {m} in a fresh interpreter failed:\n{stderr}"
        out[m] = set(stdout.split())
    return out


def test_core_imports_neither_relight_nor_cli():
    loaded = _imported_by(CORE)
    for module, names in loaded.items():
        bad = sorted(n for n in names if n.startswith(("wavetensor.relight", "wavetensor.cli")))
        assert not bad, f"core module {module} imports {bad}"


def test_import_wavetensor_stays_light():
    names = _imported_by(["wavetensor"])["wavetensor"]
    heavy = subprocess.run([sys.executable, "-c", "import sys, wavetensor; print(' '.join("
                            "m for m in ('pyvista', 'trimesh', 'matplotlib', 'skimage', "
                            "'OpenImageIO') if m in sys.modules))"],
                           cwd=os.path.dirname(ROOT), capture_output=True, text=True, check=True)
    assert heavy.stdout.strip() == ""
    assert not any(n.startswith("wavetensor.relight") for n in names)


@pytest.mark.app
def test_relight_never_imports_cli():
    pytest.importorskip("trimesh")
    loaded = _imported_by(RELIGHT)
    for module, names in loaded.items():
        bad = sorted(n for n in names if n.startswith("wavetensor.cli"))
        assert not bad, f"{module} imports {bad}"


def test_cli_modules_import_cleanly():
    _imported_by(CLI)


def _meson_listed():
    listed = set()
    for folder, _dirs, files in os.walk(PKG):
        if "meson.build" in files:
            with open(os.path.join(folder, "meson.build"), encoding="utf-8") as fh:
                text = fh.read()
            rel = os.path.relpath(folder, PKG)
            base = "" if rel == "." else rel + "/"
            for name in re.findall(r"'([^']+\.(?:py|pxd|typed))'", text):
                listed.add(base + name)
            for block in re.findall(r"foreach ext : \[([^\]]*)\]", text):
                listed |= {base + n + ".pyx" for n in re.findall(r"'(\w+)'", block)}
    return listed


def test_meson_builds_and_installs_every_source_file():
    listed = _meson_listed()
    for folder, dirs, files in os.walk(PKG):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for name in files:
            if name.endswith((".py", ".pxd", ".pyx", ".typed")):
                rel = os.path.relpath(os.path.join(folder, name), PKG).replace(os.sep, "/")
                assert rel in listed, f"wavetensor/{rel} is not named in any meson.build"


def test_one_version_source():
    import wavetensor

    printed = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "print_version.py")],
                             capture_output=True, text=True, check=True).stdout.strip()
    assert printed == wavetensor.__version__ == importlib.metadata.version("wavetensor")
    with open(os.path.join(ROOT, "pyproject.toml"), encoding="utf-8") as fh:
        pyproject = fh.read()
    assert re.search(r"^version\s*=", pyproject, re.M) is None, "the version lives in _version.py"
    assert 'dynamic = ["version"]' in pyproject


def test_command_modules_are_thin():
    folder = os.path.join(PKG, "cli")
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py"):
            with open(os.path.join(folder, name), encoding="utf-8") as fh:
                lines = len(fh.read().splitlines())
            assert lines <= MAX_COMMAND_LINES, f"wavetensor/cli/{name} has {lines} lines"


def test_benchmarks_call_the_library_not_the_cli():
    folder = os.path.join(ROOT, "benchmarks")
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py"):
            with open(os.path.join(folder, name), encoding="utf-8") as fh:
                text = fh.read()
            assert "wavetensor.cli" not in text and "subprocess" not in text, name


def test_user_docs_name_only_public_paths():
    paths = [os.path.join(ROOT, "README.md")]
    docs = os.path.join(ROOT, "docs")
    paths += [os.path.join(docs, n) for n in sorted(os.listdir(docs)) if n.endswith(".md")]
    for path in paths:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        private = sorted(set(re.findall(r"wavetensor(?:\.\w+)*\._\w+", text)))
        assert not private, f"{os.path.relpath(path, ROOT)} names private paths {private}"


def test_public_names_exported():
    import wavetensor as wt

    assert issubclass(wt.CacheWarning, Warning)
    assert issubclass(wt.MemoryBudgetError, MemoryError)
    assert os.path.exists(os.path.join(os.path.dirname(wt.__file__), "py.typed"))
