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
                                    "wavetensor._quadrature", "wavetensor.relight"])
def test_docstring_examples(module):
    """The numpydoc Examples sections run (against the installed package)."""
    import doctest
    import importlib

    if module == "wavetensor.relight":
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
