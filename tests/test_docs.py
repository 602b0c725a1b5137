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


def test_readme_example_runs():
    code = re.findall(r"```python\n(.*?)```", _read("README.md"), flags=re.S)
    assert code, "README has a python example"
    exec(compile(code[0], "README.md", "exec"), {})


@pytest.mark.parametrize("module", ["wavetensor._families", "wavetensor._transforms",
                                    "wavetensor._tensor", "wavetensor._connection",
                                    "wavetensor._quadrature"])
def test_docstring_examples(module):
    """The numpydoc Examples sections run (against the installed package)."""
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
