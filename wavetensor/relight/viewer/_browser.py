"""Headless system Chromium through Playwright, and a probe of when a WebGL canvas repaints.

The probe measures in the page what a user sees: ``performance.now()`` when a request leaves
the page, then every ``requestAnimationFrame`` a 16 x 16 thumbnail of the largest canvas is
compared with the one taken before the request; the first frame that differs is the repaint.
The canvas is readable because an init script asks every WebGL context for
``preserveDrawingBuffer: true`` (three.js and vtk.js both honour what ``getContext`` returns).

Used by ``benchmarks/bench_viewer.py`` and ``tests/test_viewer_browser.py``; Chromium is Debian's
``chromium`` package (``tools/install_system_deps.sh``), never a browser download.
"""
from __future__ import annotations

import os
import shutil

__all__ = ["CHROMIUM_ARGS", "PROBE_JS", "chromium_path", "launch", "wait_canvas",
           "canvas_signature", "time_repaint"]

#: WebGL in headless Chromium without a GPU: ANGLE on SwiftShader (software rendering).
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
                 "--disable-dev-shm-usage"]

PROBE_JS = r"""
(() => {
  const orig = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (kind, attrs) {
    if (kind === 'webgl' || kind === 'webgl2' || kind === 'experimental-webgl') {
      attrs = Object.assign({}, attrs || {}, {preserveDrawingBuffer: true});
    }
    return orig.call(this, kind, attrs);
  };
  window.__wtCanvas = () => {
    let best = null;
    for (const c of document.querySelectorAll('canvas')) {
      if (!best || c.width * c.height > best.width * best.height) best = c;
    }
    return best;
  };
  window.__wtSig = () => {
    const c = window.__wtCanvas();
    if (!c || !c.width) return null;
    const t = document.createElement('canvas');
    t.width = 16; t.height = 16;
    const g = t.getContext('2d');
    g.drawImage(c, 0, 0, 16, 16);
    return Array.from(g.getImageData(0, 0, 16, 16).data);
  };
  window.__wtDiff = (a, b) => {
    if (!a || !b) return 0;
    let d = 0;
    for (let i = 0; i < a.length; i++) d += Math.abs(a[i] - b[i]);
    return d / a.length;
  };
  // request -> repaint: run `trigger` (a function of the page), then wait for the first
  // animation frame whose canvas differs from the one before it by more than `thresh`.
  window.__wtTimeRepaint = async (trigger, thresh, timeoutMs) => {
    const before = window.__wtSig();
    const t0 = performance.now();
    await trigger();
    const tSent = performance.now();
    while (performance.now() - t0 < timeoutMs) {
      const ts = await new Promise(r => requestAnimationFrame(r));
      const d = window.__wtDiff(before, window.__wtSig());
      if (d > thresh) return {ms: performance.now() - t0, sent_ms: tSent - t0, diff: d};
    }
    return {ms: null, sent_ms: tSent - t0, diff: 0};
  };
})();
"""


def chromium_path():
    """The system Chromium (``$WAVETENSOR_CHROMIUM``, then ``chromium`` on PATH), or None."""
    for cand in (os.environ.get("WAVETENSOR_CHROMIUM"), "chromium", "chromium-browser"):
        if cand:
            path = shutil.which(cand) or (cand if os.path.isfile(cand) else None)
            if path:
                return path
    return None


def launch(playwright, width=960, height=640):
    """A headless system Chromium and a page with :data:`PROBE_JS` installed."""
    path = chromium_path()
    if path is None:
        raise RuntimeError("no system Chromium: install Debian's 'chromium' package "
                           "(tools/install_system_deps.sh) or set WAVETENSOR_CHROMIUM")
    browser = playwright.chromium.launch(executable_path=path, headless=True, args=CHROMIUM_ARGS)
    page = browser.new_page(viewport={"width": width, "height": height})
    page.add_init_script(PROBE_JS)
    return browser, page


def wait_canvas(page, timeout_s=60.0, settle_frames=10):
    """Wait until the largest canvas shows something (not uniform) and stops changing."""
    page.wait_for_function(
        "() => { const s = window.__wtSig(); if (!s) return false;"
        " let lo = 255, hi = 0; for (let i = 0; i < s.length; i += 4) {"
        " lo = Math.min(lo, s[i]); hi = Math.max(hi, s[i]); } return hi - lo > 8; }",
        timeout=timeout_s * 1000)
    page.evaluate(
        """async (n) => { let prev = window.__wtSig(), still = 0;
           for (let k = 0; k < 600 && still < n; k++) {
             await new Promise(r => requestAnimationFrame(r));
             const s = window.__wtSig(); still = window.__wtDiff(prev, s) < 0.01 ? still + 1 : 0;
             prev = s; } }""", settle_frames)


def canvas_signature(page):
    """The 16 x 16 RGBA thumbnail of the largest canvas, as a flat list."""
    return page.evaluate("() => window.__wtSig()")


def time_repaint(page, trigger_js, thresh=1.0, timeout_s=60.0):
    """Milliseconds from running ``trigger_js`` (an async function body) to the repaint.

    Returns
    -------
    dict
        ``ms`` (None if no repaint within ``timeout_s``), ``sent_ms`` (when the trigger
        returned) and ``diff`` (mean absolute change of the thumbnail, 0-255).
    """
    return page.evaluate(
        f"async () => window.__wtTimeRepaint(async () => {{ {trigger_js} }}, {thresh}, "
        f"{timeout_s * 1000})")
