"""The two candidate frameworks of the viewer, as servers a benchmark can push colours to.

Each target serves one triangle mesh of P vertices on 127.0.0.1 and replaces its per-vertex
colours on :meth:`push`, the way the viewer would after each frame:

* :class:`ViserTarget` — viser (three.js in the page): the mesh is a GLB scene node
  (``wavetensor.relight.viewer._glb``: unlit, COLOR_0), re-sent with the new colours;
* :class:`TrameTarget` — trame + trame-vtk (PyVista's web path): a ``VtkLocalView`` (vtk.js
  renders in the page) whose point scalars are replaced, then ``view.update()``.
"""
from __future__ import annotations

import asyncio
import threading
import time

import numpy as np

__all__ = ["torus", "colours", "ViserTarget", "TrameTarget", "TARGETS"]


def torus(P):
    """A torus grid of about ``P`` vertices: (vertices, faces)."""
    nu = int(round(np.sqrt(P * 2.0)))
    nv = max(3, int(round(P / nu)))
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    U, V = np.meshgrid(u, v, indexing="ij")
    R, r = 1.0, 0.35
    xyz = np.stack([(R + r * np.cos(V)) * np.cos(U), r * np.sin(V),
                    (R + r * np.cos(V)) * np.sin(U)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = i * nv + j
    b = ((i + 1) % nu) * nv + j
    c = ((i + 1) % nu) * nv + (j + 1) % nv
    d = i * nv + (j + 1) % nv
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    return xyz, faces


def colours(P, k):
    """Frame ``k``'s colours (P, 3) uint8: a band pattern whose hue alternates with k."""
    base = np.array([[230, 60, 40], [40, 90, 230]][k % 2], np.uint8)
    out = np.tile(base, (P, 1))
    out[(np.arange(P) // 97) % 2 == 0] //= 2
    return out


class ViserTarget:
    """viser server with one GLB mesh whose colours :meth:`push` replaces."""

    name = "viser"

    def __init__(self, vertices, faces, port):
        import viser
        from _glb import GlbMesh

        self.server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        self.glb = GlbMesh(vertices, faces)
        self.P = len(vertices)
        self.server.initial_camera.position = (0.0, 2.6, 2.6)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.0)
        self.handle = self.server.scene.add_glb("/mesh", self.glb.payload(colours(self.P, 0)))
        self.url = f"http://127.0.0.1:{port}/"

    def push(self, k):
        t0 = time.perf_counter()
        self.handle.glb_data = self.glb.payload(colours(self.P, k))
        return time.perf_counter() - t0

    def close(self):
        self.server.stop()


class TrameTarget:
    """trame server with a vtk.js local view of one mesh whose point colours :meth:`push`
    replaces."""

    name = "trame"

    def __init__(self, vertices, faces, port):
        import vtk
        from trame.app import get_server
        from trame.ui.html import DivLayout
        from trame.widgets import html
        from trame.widgets import vtk as vtkw
        from vtk.util.numpy_support import numpy_to_vtk

        from wavetensor.relight.viewer._server import triangle_polydata

        self._to_vtk = numpy_to_vtk
        poly = triangle_polydata(vertices, faces)
        self.poly, self.P = poly, len(vertices)
        self._set(0)
        mapper = vtk.vtkPolyDataMapper()
        mapper.SetInputData(poly)
        mapper.SetColorModeToDirectScalars()
        mapper.SetScalarModeToUsePointData()
        actor = vtk.vtkActor()
        actor.SetMapper(mapper)
        actor.GetProperty().LightingOff()
        ren = vtk.vtkRenderer()
        ren.SetBackground(1, 1, 1)
        ren.AddActor(actor)
        rw = vtk.vtkRenderWindow()
        rw.AddRenderer(ren)
        rw.SetOffScreenRendering(1)
        cam = ren.GetActiveCamera()
        cam.SetPosition(0.0, 2.6, 2.6)
        cam.SetFocalPoint(0.0, 0.0, 0.0)
        self.server = get_server(f"bench-{port}", client_type="vue2")
        with DivLayout(self.server):
            with html.Div(style="width:100vw;height:100vh"):
                self.view = vtkw.VtkLocalView(rw)
        self.loop = asyncio.new_event_loop()
        started = threading.Event()

        def run():
            asyncio.set_event_loop(self.loop)
            self.loop.call_soon(started.set)
            self.loop.run_until_complete(self.server.start(
                exec_mode="coroutine", thread=True, port=port, open_browser=False,
                show_connection_info=False, disable_logging=True))

        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()
        started.wait(30)
        time.sleep(1.0)
        self.url = f"http://127.0.0.1:{port}/"

    def _set(self, k):
        a = self._to_vtk(colours(self.P, k), deep=True)
        a.SetName("colours")
        self.poly.GetPointData().SetScalars(a)
        self.poly.Modified()

    def push(self, k):
        t0 = time.perf_counter()

        async def update():
            self._set(k)
            self.view.update()
        asyncio.run_coroutine_threadsafe(update(), self.loop).result(60)
        return time.perf_counter() - t0

    def close(self):
        async def stop():
            await self.server.stop()
        try:
            asyncio.run_coroutine_threadsafe(stop(), self.loop).result(10)
        except Exception:           # noqa: BLE001 - best effort at shutdown
            pass


TARGETS = {"viser": ViserTarget, "trame": TrameTarget}
