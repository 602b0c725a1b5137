"""The package version: its one source (meson.build and pyproject.toml read it from here)."""
__version__ = "0.1.0"
