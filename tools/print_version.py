"""Print the package version from its one source, ``wavetensor/_version.py`` (used by meson)."""
import pathlib
import re

source = pathlib.Path(__file__).resolve().parent.parent / "wavetensor" / "_version.py"
match = re.search(r'^__version__ = "([^"]+)"$', source.read_text(), re.M)
if match is None:
    raise SystemExit(f"no __version__ line in {source}")
print(match.group(1))
