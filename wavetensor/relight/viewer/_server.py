"""The viewer's page: trame + trame-vtk (a vtk.js local view) with Vuetify controls.

trame was chosen over viser by measurement (``benchmarks/bench_viewer.py``, docs/viewer.md):
replacing the per-vertex colours of a 12 k to 300 k vertex mesh reaches the page's canvas
2 to 3 times sooner through a vtk.js local view than through viser's mesh node.

Layout: the 3-D view (left: the chosen method; right, when *compare* is set: a second method
on the same frame), a drawer of controls, the environment map (drag it sideways to turn the
light), and the readouts (relighting time, error against the pixel truth on a vertex sample,
coefficients used, the server's frame counters).  Frames are computed by a
:class:`~wavetensor.relight.viewer._frames.LatestWorker`; the page's loop only files requests
and paints results, so it never blocks.
"""
from __future__ import annotations

import asyncio
import base64
import io
import itertools
import threading
import time

import numpy as np

from wavetensor.relight.viewer._frames import LatestWorker
from wavetensor.relight.viewer._model import METHODS, FrameParams

__all__ = ["ViewerApp", "METHOD_DEFAULT_FAMILIES", "families_for"]

#: Families a method switches to when the current ones do not suit it.
METHOD_DEFAULT_FAMILIES = {"haar": ("haar", "haar", "haar"), "split": ("haar", "db3", "db3"),
                           "basis": ("haar", "db3", "db3")}
_COUNTER = itertools.count()
#: Readout and control names of the page's state (the browser test reads the readouts).
_CONTROLS = ("rotate_env", "method", "fam_v", "fam_t", "fam_l", "boundary", "v_budget",
             "t_budget", "l_budget", "exposure", "compare", "orbit")


def families_for(method, families, boundary="interval"):
    """The bases a switch to ``method`` keeps or picks: the current ones where they suit it
    (and are not all Haar for a smooth route), else :data:`METHOD_DEFAULT_FAMILIES`.

    Parameters
    ----------
    method : str
    families : tuple of str
        The current (V, T, L) bases.
    boundary : str

    Returns
    -------
    tuple of str
    """
    from wavetensor.relight._inputs import route_for

    fams = tuple(str(f).strip().lower() for f in families)
    want = METHOD_DEFAULT_FAMILIES.get(method)
    if want is None:
        return tuple(families)
    if method != "haar" and fams == ("haar", "haar", "haar"):
        return want
    try:
        route_for(fams, method, boundary)
    except ValueError:
        return want
    return tuple(families)


def triangle_polydata(vertices, faces):
    """A ``vtkPolyData`` of the triangles ``faces`` (F, 3) over ``vertices`` (P, 3), the
    points as float32 (what the page draws), no scalars yet."""
    import vtk
    from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray

    poly = vtk.vtkPolyData()
    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(vertices, np.float32), deep=True))
    poly.SetPoints(pts)
    offsets = np.arange(0, 3 * len(faces) + 1, 3, dtype=np.int64)
    cells = vtk.vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_to_vtkIdTypeArray(np.asarray(faces, np.int64).ravel(), deep=True))
    poly.SetPolys(cells)
    return poly


def _png_data_url(rgb):
    """An (H, W, 3) float image in [0, 1] as a PNG data URL (matplotlib's writer)."""
    import matplotlib.image as mpimg

    buf = io.BytesIO()
    mpimg.imsave(buf, np.clip(rgb, 0, 1), format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


class ViewerApp:
    """The viewer's server: one scene, a page on ``host:port``.

    Parameters
    ----------
    model : ViewerModel
        What is relit.
    params : FrameParams, optional
        The first frame's parameters.
    host : str
        Address to bind (default 127.0.0.1: this machine only).
    port : int
        Port (0: any free one).
    """

    def __init__(self, model, params=None, *, host="127.0.0.1", port=0):
        import vtk
        from trame.app import get_server

        self.model = model
        self.host, self.port = host, int(port)
        p0 = (params or FrameParams()).checked(model.N)
        self._vtk = vtk
        self.frames_shown = 0
        self._seq = itertools.count(1)
        self._loop = None
        self._paint_lock = threading.Lock()
        self._to_paint = None
        self._started = threading.Event()
        self._thread = None
        self.server = get_server(f"wavetensor-view-{next(_COUNTER)}", client_type="vue3")
        s = self.server.state
        s.update({
            "rotate_env": p0.rotate_env, "method": p0.method, "fam_v": p0.families[0],
            "fam_t": p0.families[1], "fam_l": p0.families[2], "boundary": p0.boundary,
            "v_budget": p0.v_budget, "t_budget": p0.t_budget, "l_budget": p0.l_budget,
            "exposure": p0.exposure, "compare": "none", "orbit": p0.orbit,
            "methods": list(METHODS), "compare_methods": ["none"] + list(METHODS),
            "budget_max": model.N,
            "r_main": "", "r_compare": "", "r_message": "", "r_status": "starting",
            "r_frame": 0, "r_server": "", "env_img": "", "wt_t0": 0, "page_ms": None,
            "title": f"wavetensor view: {model.name}, {model.P:,} vertices, cube map "
                     f"6x{model.n}x{model.n}",
            "view_note": model.VIEW_NOTE_DYNAMIC if model.view_dependent else model.VIEW_NOTE,
        })
        self._build_scene()
        self._build_ui()
        s.change(*_CONTROLS)(self._on_change)
        self.server.trigger("wt_set")(self.set_controls)
        self.worker = LatestWorker(self._compute, self._deliver, self._fail)

    # ---------------------------------------------------------------- vtk scene
    def _polydata(self, offset):
        vtk = self._vtk
        v = self.model.vertices + np.asarray(offset)
        poly = triangle_polydata(v, self.model.faces)
        self._set_colours(poly, np.full((len(v), 3), 90, np.uint8))
        mapper = vtk.vtkPolyDataMapper()
        mapper.SetInputData(poly)
        mapper.SetColorModeToDirectScalars()
        mapper.SetScalarModeToUsePointData()
        actor = vtk.vtkActor()
        actor.SetMapper(mapper)
        actor.GetProperty().LightingOff()       # the colours are the relit radiance
        return poly, actor

    @staticmethod
    def _set_colours(poly, colours):
        from vtk.util.numpy_support import numpy_to_vtk

        arr = numpy_to_vtk(np.ascontiguousarray(colours, np.uint8), deep=True)
        arr.SetName("radiance")
        poly.GetPointData().SetScalars(arr)
        poly.Modified()

    def _build_scene(self):
        vtk = self._vtk
        v = self.model.vertices
        cam = getattr(self.model, "camera", None)
        # the compare mesh sits to the right of the first as the first camera sees it
        if cam is not None:
            right = np.cross(cam.focal_point - cam.position, cam.up)
        else:
            right = np.array([1.0, 0.0, 0.0])
        right = right / max(np.linalg.norm(right), 1e-300)
        extent = float(np.abs((v - v.mean(axis=0)) @ right).max()) if len(v) else 1.0
        self.poly, self.actor = self._polydata((0.0, 0.0, 0.0))
        self.poly2, self.actor2 = self._polydata(2.2 * extent * right)
        ren = vtk.vtkRenderer()
        ren.SetBackground(0.12, 0.12, 0.14)
        ren.AddActor(self.actor)
        ren.ResetCamera()
        if cam is not None:
            c = ren.GetActiveCamera()
            c.SetPosition(*cam.position)
            c.SetFocalPoint(*cam.focal_point)
            c.SetViewUp(*cam.up)
            c.SetViewAngle(float(cam.view_angle))
            ren.ResetCameraClippingRange()
        rw = vtk.vtkRenderWindow()
        rw.AddRenderer(ren)
        rw.SetOffScreenRendering(1)
        self.renderer, self.render_window = ren, rw

    # ---------------------------------------------------------------- page
    def _build_ui(self):
        from trame.ui.vuetify3 import SinglePageWithDrawerLayout
        from trame.widgets import client, html
        from trame.widgets import vtk as vtkw
        from trame.widgets import vuetify3 as v3

        with SinglePageWithDrawerLayout(self.server, full_height=True) as layout:
            layout.title.set_text("wavetensor view")
            with layout.toolbar:
                v3.VSpacer()
                html.Div("{{ title }}", classes="text-caption mr-4", id="wt-title")
            with layout.drawer as drawer:
                drawer.width = 340
                with html.Div(classes="pa-2"):
                    html.Div("Environment map (drag sideways to turn the light)",
                             classes="text-caption")
                    html.Img(src=("env_img",), id="wt-envmap", draggable="false",
                             style="width: 100%; image-rendering: pixelated; cursor: ew-resize;"
                                   " user-select: none;",
                             mousedown="$event.preventDefault()",
                             mousemove="$event.buttons === 1 && (rotate_env = "
                                       "Math.round(((rotate_env + $event.movementX * 1.5) % 360"
                                       " + 360) % 360))",
                             __events=["mousedown", "mousemove"])
                    v3.VSlider(v_model=("rotate_env",), min=0, max=360, step=1,
                               label="light", hide_details=True, density="compact",
                               thumb_label=True, id="wt-light")
                    v3.VSlider(v_model=("orbit",), min=0, max=360, step=1,
                               label="camera", hide_details=True, density="compact",
                               thumb_label=True, id="wt-orbit")
                    v3.VSelect(v_model=("method",), items=("methods",), label="method",
                               density="compact", hide_details=True, id="wt-method")
                    with html.Div(classes="d-flex"):
                        v3.VTextField(v_model=("fam_v",), label="V basis", density="compact",
                                      hide_details=True, id="wt-fam-v")
                        v3.VTextField(v_model=("fam_t",), label="T basis", density="compact",
                                      hide_details=True, id="wt-fam-t")
                        v3.VTextField(v_model=("fam_l",), label="L basis", density="compact",
                                      hide_details=True, id="wt-fam-l")
                    v3.VSelect(v_model=("boundary",), items=("['interval', 'periodic']",),
                               label="boundary", density="compact", hide_details=True)
                    for key, label in (("v_budget", "V budget"), ("t_budget", "T budget"),
                                       ("l_budget", "L budget")):
                        v3.VSlider(v_model=(key,), min=1, max=("budget_max",), step=1,
                                   label=label, hide_details=True, density="compact",
                                   thumb_label=True, id=f"wt-{key}")
                    v3.VSlider(v_model=("exposure",), min=-6, max=6, step=0.25,
                               label="exposure", hide_details=True, density="compact",
                               thumb_label=True)
                    html.Div("light {{ rotate_env }}° · camera {{ orbit }}° · V {{ v_budget }} · "
                             "T {{ t_budget }} · "
                             "L {{ l_budget }} · exposure {{ exposure }}",
                             classes="text-caption", id="wt-values")
                    v3.VSelect(v_model=("compare",), items=("compare_methods",),
                               label="compare with (right)", density="compact",
                               hide_details=True, id="wt-compare")
            with layout.content:
                # the page's own clock: a control change stamps wt_t0, the next frame's arrival
                # reads page_ms (request to result received, measured in the browser)
                for name in _CONTROLS:
                    client.ClientStateChange(value=name, change="wt_t0 = Date.now()")
                client.ClientStateChange(value="r_frame",
                                         change="wt_t0 && (page_ms = Date.now() - wt_t0)")
                with html.Div(style="position: relative; width: 100%; height: 100%;"):
                    view = vtkw.VtkLocalView(self.render_window, id="wt-view")
                    self.view = view
                    with html.Div(style="position: absolute; left: 8px; top: 8px; color: #eee;"
                                        " font: 13px monospace; background: rgba(0,0,0,.55);"
                                        " padding: 6px; max-width: 70%; pointer-events: none;"):
                        html.Div("{{ r_main }}", id="wt-readout")
                        html.Div("{{ r_compare }}", id="wt-readout-compare",
                                 v_show="r_compare")
                        html.Div("{{ r_status }} · frame {{ r_frame }} · {{ r_server }}",
                                 id="wt-status")
                        html.Div("page: request to result received {{ page_ms }} ms "
                                 "(this browser's clock)", id="wt-page-time",
                                 v_show="page_ms !== null")
                        html.Div("{{ view_note }}", id="wt-view-note",
                                 style="color: #fc6;", v_show="view_note")
                        html.Div("{{ r_message }}", id="wt-message",
                                 style="color: #f77; white-space: pre-wrap;",
                                 v_show="r_message")
        self.layout = layout

    # ---------------------------------------------------------------- frames
    def _params(self, method=None):
        s = self.server.state
        fams = (s.fam_v, s.fam_t, s.fam_l)
        m = method or s.method
        if method is not None:
            fams = families_for(m, fams, s.boundary)
        return FrameParams(rotate_env=_num(s.rotate_env, "light"), method=m,
                           families=fams, boundary=s.boundary,
                           v_budget=_int(s.v_budget, "V budget"),
                           t_budget=_int(s.t_budget, "T budget"),
                           l_budget=_int(s.l_budget, "L budget"),
                           exposure=_num(s.exposure, "exposure"),
                           orbit=_num(s.orbit, "camera"))

    def _on_change(self, method=None, **_):
        s = self.server.state
        if method is not None and getattr(self, "_last_method", method) != method:
            fams = families_for(method, (s.fam_v, s.fam_t, s.fam_l), s.boundary)
            s.fam_v, s.fam_t, s.fam_l = fams
        self._last_method = method
        self.request()

    def set_controls(self, values):
        """Set page controls from a dict (``{"rotate_env": 30}``); the page's scripts call it
        as ``trame.trigger("wt_set", [{...}])``, which resolves once the server has it.

        Parameters
        ----------
        values : dict
            Control names (``rotate_env``, ``method``, ``fam_v``, ``fam_t``, ``fam_l``,
            ``boundary``, ``v_budget``, ``t_budget``, ``l_budget``, ``exposure``,
            ``compare``) and values.

        Returns
        -------
        int
            The number of requests filed so far.
        """
        bad = sorted(set(values) - set(_CONTROLS)) if isinstance(values, dict) else ["?"]
        if bad:
            self.server.state.r_message = (f"unknown control(s) {', '.join(map(str, bad))}: "
                                           f"use {', '.join(_CONTROLS)}")
            return self.worker.submitted
        self.server.state.update(values)
        return self.worker.submitted

    def request(self):
        """File a frame for the page's current controls (the newest request wins)."""
        s = self.server.state
        try:
            main = self._params()
            comp = None if s.compare in (None, "", "none") else self._params(s.compare)
        except ValueError as exc:
            s.r_message = str(exc)
            return
        s.r_status = "computing"
        self.worker.submit((next(self._seq), time.perf_counter(), main, comp))

    def _compute(self, req):
        seq, t_req, main, comp = req
        f1 = self.model.frame(main)
        f2 = None
        if comp is not None:
            try:
                f2 = self.model.frame(comp)
            except ValueError as exc:
                f2 = exc
        return f1, f2

    def _deliver(self, req, res, seconds):
        # Every finished frame is painted, newest first: a result waits in one slot and the
        # loop paints whatever is there when it gets to it (a drag keeps repainting, and a
        # paint never queues behind stale ones).
        with self._paint_lock:
            scheduled = self._to_paint is not None
            self._to_paint = (req, res, seconds)
        if not scheduled and self._loop is not None:
            self._loop.call_soon_threadsafe(self._paint_latest)

    def _paint_latest(self):
        with self._paint_lock:
            job, self._to_paint = self._to_paint, None
        if job is not None:
            self._apply(*job)

    def _fail(self, req, exc):
        msg = str(exc) if isinstance(exc, (ValueError, TypeError, MemoryError)) else \
            f"internal error: {type(exc).__name__}: {exc}"
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self._show_error, msg)

    def _show_error(self, msg):
        with self.server.state as s:
            s.r_message = msg
            s.r_status = "error"

    def _apply(self, req, res, seconds):
        from wavetensor.relight._envmap import cube_to_cross, tonemap

        seq, t_req, main, comp = req
        f1, f2 = res
        self.last_compute_s = seconds
        t0 = time.perf_counter()
        self._set_colours(self.poly, f1.colours)
        show2 = f2 is not None and not isinstance(f2, Exception)
        if show2:
            self._set_colours(self.poly2, f2.colours)
        # the compare actor is in the scene only while shown: vtk.js gets no hidden mesh
        toggled = bool(show2) != bool(self.renderer.HasViewProp(self.actor2))
        if show2 and toggled:
            self.renderer.AddActor(self.actor2)
        elif toggled:
            self.renderer.RemoveActor(self.actor2)
        cross = cube_to_cross(self.model.envmap(f1.params.rotate_env))
        img = tonemap(cross, "reinhard", f1.params.exposure)
        with self.server.state as s:
            s.env_img = _png_data_url(img)
            s.r_main = _describe("left" if show2 else "", f1)
            s.r_compare = (_describe("right", f2) if show2 else
                           f"compare: {f2}" if isinstance(f2, Exception) else "")
            s.r_message = ""
            self.frames_shown += 1
            s.r_frame = self.frames_shown
            s.r_status = "ready"
            s.r_server = (f"server {1e3 * seconds:.0f} ms/frame; requests {self.worker.submitted},"
                          f" superseded {self.worker.superseded}")
        moved = f1.view == "camera" and f1.params.orbit != getattr(self, "_shown_orbit", 0.0)
        if moved:                               # the frame's camera: shading and view agree
            cam = self.model.camera_for(f1.params.orbit)
            vc = self.renderer.GetActiveCamera()
            vc.SetPosition(*cam.position)
            vc.SetFocalPoint(*cam.focal_point)
            vc.SetViewUp(*cam.up)
            self._shown_orbit = f1.params.orbit
        if toggled:                             # frame one mesh, or both side by side
            self.renderer.ResetCamera()
            self.renderer.GetActiveCamera().Zoom(1.3 if show2 else 1.0)
        self.view.update()
        if toggled or moved:
            self.view.push_camera()
        self.last_apply_s = time.perf_counter() - t0
        self.last_frame = f1

    # ---------------------------------------------------------------- life cycle
    @property
    def url(self):
        """The page's address."""
        return f"http://{self.host}:{self.port}/"

    def start(self, timeout=60.0):
        """Serve the page from a background thread (returns once it listens)."""
        import socket

        if self.port == 0:
            with socket.socket() as sock:
                sock.bind((self.host, 0))
                self.port = sock.getsockname()[1]
        loop = asyncio.new_event_loop()
        self._loop = loop
        failed = []

        def run():
            asyncio.set_event_loop(loop)
            try:
                loop.run_until_complete(self.server.start(
                    exec_mode="coroutine", thread=True, host=self.host, port=self.port,
                    open_browser=False, show_connection_info=False, disable_logging=True))
            except Exception as exc:            # noqa: BLE001 - reported by start()
                failed.append(exc)
            finally:
                self._started.set()

        self.server.controller.on_server_ready.add(lambda **_: self._started.set())
        self._thread = threading.Thread(target=run, name="wavetensor-view-server", daemon=True)
        self._thread.start()
        if not self._started.wait(timeout) or failed:
            raise OSError(f"the viewer could not listen on {self.host}:{self.port}"
                          + (f": {failed[0]}" if failed else " (timed out)")
                          + "; choose another port (--port P, port=P; 0: any free port)")
        self._loop.call_soon_threadsafe(self.request)
        return self

    def wait_frame(self, count=1, timeout=60.0):
        """Block until ``count`` frames have been shown in total; False on timeout."""
        end = time.monotonic() + timeout
        while self.frames_shown < count:
            if time.monotonic() > end:
                return False
            time.sleep(0.02)
        return True

    def call(self, fn, *args, timeout=30.0):
        """Run ``fn(*args)`` on the page's event loop and return its result."""
        async def run():
            return fn(*args)
        return asyncio.run_coroutine_threadsafe(run(), self._loop).result(timeout)

    def close(self):
        """Stop the frames and the server (idempotent)."""
        self.worker.stop()
        loop = self._loop
        if loop is None or loop.is_closed():
            return

        async def stop():
            await self.server.stop()
        try:
            asyncio.run_coroutine_threadsafe(stop(), loop).result(10)
        except Exception:                       # noqa: BLE001 - already stopping
            pass
        if self._thread is not None:
            self._thread.join(10)
        if not self._thread.is_alive() and not loop.is_running():
            loop.close()
        self._loop = None


def _int(x, what):
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{what} = {x!r}: give a whole number") from None
    if not np.isfinite(v) or v != int(v):
        raise ValueError(f"{what} = {x!r}: give a whole number")
    return int(v)


def _num(x, what):
    try:
        return float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{what} = {x!r}: give a number") from None


def _describe(side, f):
    c = f.coefficients
    parts = [f"{side + ': ' if side else ''}{f.params.method} {','.join(f.params.families)}"
             if f.params.method not in ("pixel", "sh") else
             f"{side + ': ' if side else ''}{f.params.method}",
             f"relight {1e3 * f.relight_s:.1f} ms",
             f"error {f.error:.4f} vs pixel truth ({f.truth_kind}, {f.truth_count} vertices)",
             f"coefficients: {c['stored_per_vertex']:.0f}/vertex stored, "
             f"{c['lighting']} lighting"]
    if "nnz_M" in c:
        parts[-1] += f", nnz(M) {c['nnz_M']}"
    if f.view == "camera":
        parts.append(f"view: camera {f.params.orbit:.0f}° (BRDF table)")
    return " · ".join(parts)
