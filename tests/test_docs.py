"""Documentation that must not drift from the code: README commands, CI script, API reference."""
import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def _read(*parts):
    with open(os.path.join(ROOT, *parts), encoding="utf-8") as fh:
        return fh.read()


def _readme_commands():
    return re.findall(r"```bash\n(.*?)\n```", _read("README.md"), flags=re.S)


def test_readme_gives_exactly_two_commands():
    commands = _readme_commands()
    assert len(commands) == 2, commands
    assert all("\n" not in c for c in commands), "each README command is one copy-paste line"


def test_ci_runs_the_readme_test_command_verbatim():
    test_command = _readme_commands()[1]
    assert "pytest" in test_command
    ci_lines = [line.strip() for line in _read(".ci", "run").splitlines()]
    assert test_command.strip() in ci_lines


def test_api_reference_is_current():
    pytest.importorskip("wavetensor")
    spec = os.path.join(ROOT, "tools", "generate_api_docs.py")
    code = ("import importlib.util, sys; "
            f"s = importlib.util.spec_from_file_location('g', {spec!r}); "
            "m = importlib.util.module_from_spec(s); s.loader.exec_module(m); "
            "sys.stdout.write(m.render())")
    fresh = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           cwd=os.path.dirname(spec)).stdout
    assert fresh == _read("docs", "api.md"), "run: python tools/generate_api_docs.py"


@pytest.mark.app
def test_relighting_guide_example_runs():
    """The Python example of docs/relighting.md (load, precompute, relight, metrics) runs."""
    pytest.importorskip("trimesh")
    code = re.findall(r"```python\n(.*?)```", _read("docs", "relighting.md"), flags=re.S)
    assert code, "docs/relighting.md has a python example"
    exec(compile(code[0], "docs/relighting.md", "exec"), {})


def test_readme_example_runs():
    code = re.findall(r"```python\n(.*?)```", _read("README.md"), flags=re.S)
    assert code, "README has a python example"
    exec(compile(code[0], "README.md", "exec"), {})


@pytest.mark.parametrize("module", ["wavetensor._families", "wavetensor._transforms",
                                    "wavetensor._tensor", "wavetensor._connection",
                                    "wavetensor._quadrature", "wavetensor.relight",
                                    "wavetensor.relight.viewer",
                                    "wavetensor.relight.viewer._frames"])
def test_docstring_examples(module):
    """The numpydoc Examples sections run (against the installed package)."""
    import doctest
    import importlib

    if module.startswith("wavetensor.relight"):
        pytest.importorskip("trimesh")
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def _public_callables():
    import importlib
    import inspect

    out = []
    for module in ("wavetensor", "wavetensor.relight", "wavetensor.relight.baselines"):
        try:
            mod = importlib.import_module(module)
        except ImportError:           # the app extras are missing: the core is still checked
            continue
        for name in mod.__all__:
            obj = getattr(mod, name)
            if name.startswith("__") or (inspect.isclass(obj) and issubclass(obj, BaseException)):
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                out.append((f"{module}.{name}", obj))
    return out


def test_public_api_has_complete_numpydoc_sections():
    """Every public function documents its Parameters (if it takes any) and Returns; every
    public class its Parameters or Attributes."""
    import inspect

    problems = []
    for qualname, obj in _public_callables():
        doc = inspect.getdoc(obj) or ""
        params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
        if inspect.isclass(obj):
            if params and not re.search(r"^(Parameters|Attributes)\n-{5,}", doc, re.M):
                problems.append(f"{qualname}: no Parameters/Attributes section")
            continue
        if params and not re.search(r"^Parameters\n-{10}", doc, re.M):
            problems.append(f"{qualname}: no Parameters section")
        if not re.search(r"^Returns\n-{7}", doc, re.M):
            problems.append(f"{qualname}: no Returns section")
    assert not problems, "\n".join(problems)


#: File types whose text may cite the design contract.
_CITING_SUFFIXES = (".py", ".md", ".pyx", ".pxd", ".h", ".c", ".toml", "meson.build")
#: ``docs/design.md §2.1``, also ``docs/design.md`` (section 3) and ``docs/design.md section 2.1``
#: (the form the ASCII-only C sources use).
_DESIGN_CITATION = re.compile(r"docs/design\.md`{0,2}\s*(?:§\s*|\(?section\s+)(\d+(?:\.\d+)?)")
#: The external contract cited as a document: the uppercase word followed by a section sign or
#: ".md", or preceded by "the".  Code names such as ``SPEC =`` or ``_SPEC`` do not match.
_SPEC_CITATION = re.compile(r"\bSPEC(?:\s*§|\.md)|\b[Tt]he\s+SPEC\b")
_SKIP_DIRS = {".git", ".venv", "build", "node_modules", "__pycache__", ".pytest_cache"}


def _citing_files():
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = sorted(d for d in dirs if d not in _SKIP_DIRS and not d.startswith(".mesonpy"))
        for name in sorted(files):
            if name.endswith(_CITING_SUFFIXES):
                path = os.path.join(folder, name)
                with open(path, encoding="utf-8", errors="replace") as fh:
                    yield os.path.relpath(path, ROOT), fh.read()


def _design_sections():
    """Section numbers of docs/design.md: ``## 2. Mathematics`` gives "2", ``### 2.1 Bases`` "2.1"."""
    return set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? \S", _read("docs", "design.md"), flags=re.M))


def test_design_contract_has_every_section():
    assert _design_sections() >= {"1", "2", "2.1", "2.2", "2.3", "2.4", "3", "4", "5", "6", "7", "8"}


def test_design_citations_name_existing_sections():
    """Every ``docs/design.md §N[.M]`` in the sources and docs names a heading of that page."""
    sections = _design_sections()
    cited, missing = 0, []
    for rel, text in _citing_files():
        for m in _DESIGN_CITATION.finditer(text):
            cited += 1
            if m.group(1) not in sections:
                line = text.count("\n", 0, m.start()) + 1
                missing.append(f"{rel}:{line}: §{m.group(1)}")
    assert cited > 0, "no citation of docs/design.md found: is the pattern still right?"
    assert not missing, "citations of sections docs/design.md does not have:\n" + "\n".join(missing)


def test_nothing_cites_an_external_spec():
    """The contract is docs/design.md; no file cites a SPEC document that does not ship."""
    found = []
    for rel, text in _citing_files():
        for m in _SPEC_CITATION.finditer(text):
            found.append(f"{rel}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)!r}")
    assert not found, "cite docs/design.md instead of:\n" + "\n".join(found)
