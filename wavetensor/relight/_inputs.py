"""Inputs of the relighting jobs, resolved and checked before any work starts.

Each job (:func:`~wavetensor.relight.relight`, :func:`~wavetensor.relight.demo`,
:func:`~wavetensor.relight.bench`) accepts a scene, a BRDF and an environment map either as
objects or as the names the command line uses; the helpers here turn names into objects and
raise ``ValueError`` naming the argument when they cannot.
"""
from __future__ import annotations

import os

from wavetensor._config import get_memory_budget

__all__ = ["BRDFS", "ROUTES", "MAP_NAMES", "resolve_scene", "resolve_brdf", "resolve_envmap",
           "envmap_loader", "check_envmap", "check_out", "check_frames", "route_for",
           "check_row_memory", "budget_label"]

BRDFS = ("lambert", "glossy", "blinn")
ROUTES = ("auto", "tensor", "basis", "haar", "split", "entry", "double", "sh")
#: Built-in environment maps (beside ``skimage:<name>`` and image files).
BUILTIN_MAPS = ("sky", "sun", "constant")
#: The real HDR maps shipped with the package (``wavetensor/relight/data/hdri``, CC0).
SHIPPED_MAPS = ("courtyard", "forest", "interior", "studio", "sunset")
#: Every map accepted by name.
MAP_NAMES = BUILTIN_MAPS + SHIPPED_MAPS
#: Bytes per stored sparse coefficient: float64 value + int32 index.
BYTES_PER_COEFFICIENT = 12


def resolve_scene(scene, size=64, up="y"):
    """A :class:`~wavetensor.relight.Scene` from a Scene or a name (see ``load_scene``)."""
    from wavetensor.relight._scene import Scene, load_scene

    if isinstance(scene, Scene):
        return scene
    try:
        return load_scene(scene, size=size, up=up)
    except ImportError as exc:
        raise ValueError(f"scene {scene!r}: {exc}") from None


def resolve_brdf(brdf="glossy", exponent=32.0):
    """A BRDF object from a BRDF or one of :data:`BRDFS` with its lobe exponent."""
    from wavetensor.relight._brdf import make_brdf

    if not isinstance(brdf, str):
        return brdf
    if not exponent > 0:
        raise ValueError(f"exponent {exponent}: the lobe exponent must be positive")
    if brdf == "lambert":
        return make_brdf("lambert")
    return make_brdf(brdf, exponent=exponent)


def resolve_envmap(spec, n):
    """A (6, n, n, 3) cube map from an array or a map name / image path."""
    import numpy as np

    if isinstance(spec, np.ndarray):
        return check_envmap(spec, n)
    return envmap_loader(spec)(n)


def _map_hint():
    return (f"use a built-in ({', '.join(BUILTIN_MAPS)}), a shipped map "
            f"({', '.join(SHIPPED_MAPS)}), 'skimage:<name>' or an image file")


def envmap_loader(spec):
    """``at(n) -> (6, n, n, 3)``: the map ``spec`` (a name or an image path) read once.

    A file (or a shipped map) is read, checked and its codec noise clamped now, with at
    most one :class:`~wavetensor.relight._envmap.CodecNoiseWarning`; ``at(n)`` resamples
    it (a job needing the map at n and at 2n, for the reference error, reads it once).
    Errors are ValueErrors that name the map.
    """
    from wavetensor.relight._envmap import envmap_source

    spec = str(spec)
    if not spec.strip():
        raise ValueError(f"envmap {spec!r}: the name is empty; {_map_hint()}")
    if (spec not in MAP_NAMES and not spec.startswith("skimage:")
            and not os.path.splitext(spec)[1] and not os.path.exists(spec)):
        raise ValueError(f"envmap {spec!r}: no such map ({_map_hint()}) and no such file")
    try:
        at = envmap_source(spec)
    except FileNotFoundError:
        if os.path.splitext(spec)[1] or os.sep in spec:
            raise ValueError(f"envmap {spec!r}: the file does not exist") from None
        raise ValueError(f"envmap {spec!r}: no such map ({_map_hint()})") from None

    def checked(n):
        return check_envmap(at(n), n, spec)
    return checked


def check_frames(frames, what="frames"):
    """A number of timed frames between 1 and 1000 (``MAX_FRAMES``)."""
    from wavetensor.relight._defaults import MAX_FRAMES

    if isinstance(frames, bool) or not isinstance(frames, int) and not hasattr(frames, "__index__"):
        raise TypeError(f"{what} = {frames!r}: give a whole number of frames")
    frames = int(frames)
    if not 1 <= frames <= MAX_FRAMES:
        raise ValueError(f"{what} = {frames}: time between 1 and {MAX_FRAMES} frames")
    return frames


def check_out(out, what="out"):
    """``out`` as a string, refusing an empty folder name (which would write into the
    working directory)."""
    text = os.fspath(out)
    if not str(text).strip():
        raise ValueError(f"{what} = {out!r}: give an output folder name (an empty name would "
                         f"write into the working directory)")
    return text


def check_envmap(L, n, what="envmap"):
    """A (6, n, n, 3) cube map with finite, non-negative radiance, or a ValueError.

    Parameters
    ----------
    L : array_like
        The cube map.
    n : int
        Face side it must have.
    what : str
        Its name in the message.

    Returns
    -------
    numpy.ndarray
        ``L`` as float64.
    """
    import numpy as np

    from wavetensor.relight._envmap import check_radiance

    L = np.asarray(L, dtype=np.float64)
    if L.shape != (6, n, n, 3):
        raise ValueError(f"envmap {what!r}: shape {L.shape}, expected (6, {n}, {n}, 3)")
    check_radiance(L, repr(what))
    return L


def route_for(families, route, boundary="periodic"):
    """The contraction route for ``route='auto'``, or ``route`` checked against the bases."""
    if route not in ROUTES:
        raise ValueError(f"method {route!r}: choose from {', '.join(ROUTES)}")
    all_haar = tuple(families) == ("haar", "haar", "haar")
    if route in ("double", "sh"):          # the baselines (wavetensor.relight.baselines)
        return route
    if route == "entry":                   # the grouped route of a changing view (dynamic/)
        return route
    if route != "auto":
        if route == "haar" and not all_haar:
            raise ValueError(f"method 'haar' (Ng et al.'s closed form) needs families "
                             f"haar,haar,haar, got {','.join(families)}")
        if route == "split" and tuple(families)[0] != "haar":
            raise ValueError(f"method {route!r} needs Haar visibility, got "
                             f"{','.join(families)}; use method 'basis'")
        return route
    if all_haar:
        return "haar"
    if boundary != "periodic" and tuple(families)[0] == "haar":
        return "split"           # the factored contraction's numbers, dense coarse block
    # Interval binding tensors exist (explicit branches), but their coarse levels are whole-
    # face polynomial modes: the tensor is far denser than the periodic one, so the factored
    # contraction (the same numbers) is the faster default there.
    return "tensor" if boundary == "periodic" else "basis"


def check_row_memory(P, N, v_budget, t_budget):
    """Refuse coefficient rows that would not fit the memory budget, before any work."""
    per_row = (N if v_budget is None else min(v_budget, N)) + \
        (N if t_budget is None else min(t_budget, N))
    need = P * per_row * BYTES_PER_COEFFICIENT
    if need > get_memory_budget():
        from wavetensor._config import MemoryBudgetError

        raise MemoryBudgetError(
            f"storing {per_row} coefficients per vertex for {P} vertices needs "
            f"{need / 2**30:.1f} GiB, over the memory budget "
            f"({get_memory_budget() / 2**30:.1f} GiB); give v_budget / t_budget "
            f"(--v-budget / --t-budget, e.g. 128) or raise WAVETENSOR_MEMORY_BUDGET")


def budget_label(b):
    """``"all"`` for an untruncated budget, else the number as text."""
    return "all" if b is None else str(b)
