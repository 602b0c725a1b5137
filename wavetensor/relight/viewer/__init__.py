"""An interactive relighting viewer in the browser (issue 23; docs/viewer.md).

:func:`view` serves a local page (127.0.0.1 by default) showing the relit mesh: drag the
environment map to turn the light, orbit the camera, change the method (Haar closed form, D6
by the split route, the factored contraction, the pixel domain, the double-product and SH
baselines), the bases and their boundary, the three budgets and the exposure; the page reads
out the relighting time, the error against the pixel-domain truth on a vertex sample and the
coefficients used, and can show a second method beside the first on the same frame.

Built on trame + trame-vtk (a vtk.js local view), chosen over viser by measuring the update
latency of per-vertex colours (``benchmarks/bench_viewer.py``).  Needs the ``view`` extra
(``pip install ".[view]"``); the rest of the package does not import it.

Examples
--------
>>> from wavetensor.relight.viewer import ViewerModel, FrameParams
>>> m = ViewerModel.from_scene("knot", "sky", n=8, size=8)
>>> f = m.frame(FrameParams(rotate_env=30.0))
>>> f.colours.shape == (m.P, 3) and f.error < 0.2
True
"""
from __future__ import annotations

from wavetensor.relight.viewer._frames import LatestWorker
from wavetensor.relight.viewer._model import (
    METHODS,
    ExpandedSource,
    Frame,
    FrameParams,
    PixelSource,
    StoreSource,
    ViewerModel,
    display_colours,
)

__all__ = ["METHODS", "ExpandedSource", "Frame", "FrameParams", "LatestWorker", "PixelSource",
           "StoreSource", "ViewerModel", "display_colours", "require_view_deps", "serve", "view"]

#: Modules of the ``view`` extra, and the distribution each comes from.
VIEW_MODULES = (("trame", "trame"), ("trame_vtk", "trame-vtk"), ("trame_vuetify", "trame-vuetify"),
                ("vtk", "vtk"))


def require_view_deps():
    """Import the ``view`` extra's modules, or raise ImportError naming the fix."""
    import importlib

    missing = []
    for mod, dist in VIEW_MODULES:
        try:
            importlib.import_module(mod)
        except ImportError:
            missing.append(dist)
    if missing:
        raise ImportError(f"the viewer needs {', '.join(missing)} (the 'view' extra): "
                          f"pip install \".[view]\" (in a checkout) or "
                          f"pip install \"wavetensor[view]\"")


def serve(model, params=None, *, host="127.0.0.1", port=0):
    """Start the page for ``model`` in the background and return the running app.

    Parameters
    ----------
    model : ViewerModel
    params : FrameParams, optional
        The first frame.
    host : str
        Address to bind (127.0.0.1: reachable from this machine only).
    port : int
        Port (0: a free one).

    Returns
    -------
    ViewerApp
        ``.url``, ``.wait_frame(count)``, ``.close()``.
    """
    require_view_deps()
    from wavetensor.relight.viewer._server import ViewerApp

    return ViewerApp(model, params, host=host, port=port).start()


def view(scene="knot", envmap="sky", *, n=8, brdf="glossy", exponent=32.0, size=64, up="y",
         subdivide=0, store=None, families=None, method=None, boundary="interval",
         v_budget=64, t_budget=64, l_budget=64, exposure=0.0, rotate_env=0.0,
         truth_sample=1024, host="127.0.0.1", port=8080, open_browser=True, block=True,
         progress=True, announce=None):
    """Serve the interactive viewer of ``scene`` under ``envmap``.

    Parameters
    ----------
    scene, envmap, brdf, exponent, size, up, subdivide
        As for :func:`wavetensor.relight.relight`.
    n : int
        Cube-map face side (a power of two); the rays are cast once, at this size.
    store : str, optional
        A store of ``wavetensor precompute``: its rows are viewed (its scene, n, bases,
        boundary and budgets or lower; the triple-product methods only) and the scene
        options are not used.
    families : tuple of str, optional
        The first frame's bases (default: the method's).
    method : str, optional
        The first frame's method (:data:`METHODS`; default ``"haar"``).
    boundary : {"interval", "periodic"}
    v_budget, t_budget, l_budget : int
        The first frame's budgets.
    exposure, rotate_env : float
        The first frame's exposure (stops) and map rotation (degrees).
    truth_sample : int
        Vertices of the pixel-domain truth the error is measured on.
    host : str
        Address to bind (default 127.0.0.1).
    port : int
        Port (0: a free one).
    open_browser : bool
        Open the page in the default browser.
    block : bool
        Serve until Ctrl-C (then stop cleanly and return None); False: return the running
        app at once.
    progress : bool
        A progress bar while the rays are cast.
    announce : callable, optional
        Called with the page's address once it is served (the command line prints it).

    Returns
    -------
    ViewerApp or None
    """
    require_view_deps()
    from wavetensor.relight.viewer._server import METHOD_DEFAULT_FAMILIES

    method = method or "haar"
    if method not in METHODS:
        raise ValueError(f"method {method!r}: choose one of {', '.join(METHODS)}")
    if families is None:
        families = METHOD_DEFAULT_FAMILIES.get(method, ("haar", "db3", "db3"))
    params = FrameParams(rotate_env=rotate_env, method=method, families=tuple(families),
                         boundary=boundary, v_budget=v_budget, t_budget=t_budget,
                         l_budget=l_budget, exposure=exposure)
    if store is not None:
        model = ViewerModel.from_store(store, envmap, truth_sample=truth_sample)
        params = model.first_params(params)
    else:
        model = ViewerModel.from_scene(scene, envmap, n=n, brdf=brdf, exponent=exponent,
                                       size=size, up=up, subdivide=subdivide,
                                       truth_sample=truth_sample, progress=progress)
    params = params.checked(model.N)            # clear errors before the server starts
    app = serve(model, params, host=host, port=port)
    if announce is not None:
        announce(app.url)
    if open_browser:
        import webbrowser
        webbrowser.open(app.url)
    if not block:
        return app
    import time
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        app.close()
    return None
