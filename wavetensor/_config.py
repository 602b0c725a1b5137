"""Process-wide settings: the memory budget for materialised tensors, the kernels' threads."""
from __future__ import annotations

import os
import re

__all__ = ["MemoryBudgetError", "get_memory_budget", "set_memory_budget", "parse_bytes",
           "get_threads", "set_threads"]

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
    """Bytes a single materialisation may use (``WAVETENSOR_MEMORY_BUDGET`` or 4 GiB).

    Returns
    -------
    int
        The budget in bytes.
    """
    if _budget is not None:
        return _budget
    env = os.environ.get("WAVETENSOR_MEMORY_BUDGET")
    return parse_bytes(env) if env else _DEFAULT_BUDGET


def set_memory_budget(nbytes) -> None:
    """Set the materialisation budget for this process (``None`` restores the default).

    Parameters
    ----------
    nbytes : int, str or None
        Bytes, or a size such as ``"512M"`` or ``"4G"``; ``None`` restores the default.

    Returns
    -------
    None
    """
    global _budget
    _budget = None if nbytes is None else parse_bytes(nbytes)


_threads = None


def get_threads() -> int:
    """Threads of every C kernel: :func:`set_threads`, else ``WAVETENSOR_THREADS``, else the
    number of CPUs.

    Returns
    -------
    int
        At least 1.
    """
    if _threads is not None:
        return _threads
    env = os.environ.get("WAVETENSOR_THREADS", "")
    try:
        return max(1, int(env)) if env else max(1, os.cpu_count() or 1)
    except ValueError:
        raise ValueError(f"WAVETENSOR_THREADS={env!r} is not an integer; unset it or give a "
                         f"thread count such as 2") from None


def set_threads(n=None) -> None:
    """Set the threads of every C kernel (tensor emission and sorting, relighting); ``None``
    goes back to ``WAVETENSOR_THREADS`` or the CPU count.

    Parameters
    ----------
    n : int or None
        Thread count (>= 1).

    Returns
    -------
    None
    """
    global _threads
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
        raise ValueError(f"n = {n!r}: give a thread count >= 1 (or None for the default)")
    _threads = n
    apply_threads()


def apply_threads() -> None:
    """Pass the setting to the C kernels (done at import and by :func:`set_threads`).

    The setting is a variable of the static C library, and each extension module links its own
    copy of that library: it is set in every extension whose kernels read it (the other
    kernels take their thread count as an argument)."""
    from wavetensor._ext import _binding_ext, _status

    n = get_threads()
    for ext in (_status, _binding_ext):
        ext.set_kernel_threads(n)
