"""Process-wide settings: the memory budget for materialised tensors."""
from __future__ import annotations

import os
import re

__all__ = ["MemoryBudgetError", "get_memory_budget", "set_memory_budget", "parse_bytes"]

_DEFAULT_BUDGET = 4 * 1024**3
_budget = None


class MemoryBudgetError(MemoryError):
    """Raised instead of materialising a result larger than the memory budget."""


def parse_bytes(text) -> int:
    """Parse ``"512M"``, ``"4G"``, ``"1.5GiB"`` or a plain byte count."""
    if isinstance(text, (int, float)):
        return int(text)
    m = re.fullmatch(r"\s*([0-9.]+)\s*([kKmMgGtT]?)(i?[bB])?\s*", str(text))
    if not m:
        raise ValueError(f"cannot parse memory size {text!r}; use e.g. 512M or 4G")
    mult = {"": 1, "k": 1024, "m": 1024**2, "g": 1024**3, "t": 1024**4}[m.group(2).lower()]
    return int(float(m.group(1)) * mult)


def get_memory_budget() -> int:
    """Bytes a single materialisation may use (``WAVETENSOR_MEMORY_BUDGET`` or 4 GiB)."""
    if _budget is not None:
        return _budget
    env = os.environ.get("WAVETENSOR_MEMORY_BUDGET")
    return parse_bytes(env) if env else _DEFAULT_BUDGET


def set_memory_budget(nbytes) -> None:
    """Set the materialisation budget for this process (``None`` restores the default)."""
    global _budget
    _budget = None if nbytes is None else parse_bytes(nbytes)
