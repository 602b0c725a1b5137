"""The viewer in a real browser: headless system Chromium (Debian's ``chromium``) via Playwright.

Loads the page, drags the environment map (the light), checks that the canvas changed and the
readouts updated, switches the method, shows a bad parameter's message, compares two methods
side by side, reopens a closed tab and saves a screenshot.  Skipped, with the reason, where
Playwright, the viewer's extra or a system Chromium is missing.
"""
import re
import time

import pytest

pytestmark = [pytest.mark.app, pytest.mark.browser]

pytest.importorskip("trimesh")
pytest.importorskip("trame", reason="the viewer's extra is not installed: pip install \".[view]\"")
pytest.importorskip("trame_vtk", reason="the viewer's extra is not installed: pip install \".[view]\"")
pytest.importorskip("playwright", reason="Playwright is not installed (the test extra has it)")

from wavetensor.relight.viewer import _browser as B  # noqa: E402

if B.chromium_path() is None:
    pytest.skip("no system Chromium: tools/install_system_deps.sh installs Debian's 'chromium' "
                "(or set WAVETENSOR_CHROMIUM)", allow_module_level=True)


@pytest.fixture(scope="module")
def app():
    from wavetensor.relight.viewer import ViewerModel, serve

    model = ViewerModel.from_scene("knot", "sky", n=8, size=8)
    a = serve(model)
    assert a.wait_frame(1, 60)
    yield a
    a.close()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        try:
            br, page = B.launch(pw, 1280, 800)
        except Exception as exc:               # noqa: BLE001 - a Chromium that cannot start
            pytest.skip(f"system Chromium did not start: {exc}")
        page.close()
        yield br
        br.close()


def _page(browser, url):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.add_init_script(B.PROBE_JS)
    page.goto(url)
    B.wait_canvas(page, timeout_s=60)
    page.wait_for_function("() => /frame [1-9]/.test(document.querySelector('#wt-status')"
                           "?.innerText || '')", timeout=60_000)
    return page


def _frame_no(page):
    return int(re.search(r"frame (\d+)", page.inner_text("#wt-status")).group(1))


def _wait_new_frame(page, after, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        txt = page.inner_text("#wt-status")
        if "ready" in txt and _frame_no(page) > after:
            return
        time.sleep(0.05)
    raise AssertionError(f"no new frame after {after}: {page.inner_text('#wt-status')!r}")


def _open_select(page, sel):
    page.locator(".v-select", has=page.locator(sel)).locator(".v-field").click()


def _settle(page):
    B.wait_canvas(page, timeout_s=30, settle_frames=5)


def test_page_loads_drags_switches_and_screenshots(app, browser, tmp_path):
    page = _page(browser, app.url)
    readout0 = page.inner_text("#wt-readout")
    assert re.search(r"relight [\d.]+ ms", readout0) and "error" in readout0
    assert "vs pixel truth" in readout0 and "coefficients" in readout0
    assert "precomputed" in page.inner_text("#wt-view-note")
    assert page.locator("#wt-envmap").get_attribute("src").startswith("data:image/png")
    _settle(page)
    sig0 = B.canvas_signature(page)
    n0 = _frame_no(page)

    # drag the environment map sideways: the light turns
    box = page.locator("#wt-envmap").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(12):
        page.mouse.move(x + 10 * (k + 1), y)
    page.mouse.up()
    _wait_new_frame(page, n0)
    _settle(page)
    assert "light 0°" not in page.inner_text("#wt-values")
    sig1 = B.canvas_signature(page)
    assert B_diff(sig0, sig1) > 0.5, "the canvas did not change after turning the light"
    readout1 = page.inner_text("#wt-readout")
    assert readout1 != readout0, "the readouts did not update"
    assert re.search(r"request to result received \d+ ms", page.inner_text("#wt-page-time"))

    # switch the method through the drop-down: D6 by the split route
    n1 = _frame_no(page)
    _open_select(page, "#wt-method")
    page.get_by_role("option", name="split").click()
    _wait_new_frame(page, n1)
    page.wait_for_function("() => document.querySelector('#wt-readout').innerText"
                           ".includes('split haar,db3,db3')", timeout=60_000)
    _settle(page)
    assert B_diff(sig1, B.canvas_signature(page)) > 0.0

    # compare with Haar on the same frame (right)
    n2 = _frame_no(page)
    _open_select(page, "#wt-compare")
    page.get_by_role("option", name="haar", exact=True).click()
    _wait_new_frame(page, n2)
    page.wait_for_function("() => document.querySelector('#wt-readout-compare').innerText"
                           ".includes('right: haar')", timeout=60_000)
    _settle(page)
    # turn the camera: the shading follows it (the BRDF's view-dependent table)
    sig2 = B.canvas_signature(page)
    n3 = _frame_no(page)
    page.evaluate("() => window.trame.state.set('orbit', 90)")
    _wait_new_frame(page, n3)
    page.wait_for_function("() => document.querySelector('#wt-readout').innerText"
                           ".includes('view: camera 90')", timeout=60_000)
    _settle(page)
    assert B_diff(sig2, B.canvas_signature(page)) > 0.5, "the view did not turn"
    shot = tmp_path / "viewer.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 10_000
    page.close()


def test_bad_parameter_shows_a_message_and_the_server_goes_on(app, browser):
    page = _page(browser, app.url)
    field = page.locator("#wt-fam-t")
    field.fill("nope")
    page.wait_for_function("() => document.querySelector('#wt-message').innerText"
                           ".includes('unknown wavelet family')", timeout=60_000)
    msg = page.inner_text("#wt-message")
    assert "Traceback" not in msg and "families" in msg
    n = _frame_no(page)
    field.fill("db3")
    page.evaluate("() => window.trame.state.set('method', 'basis')")
    _wait_new_frame(page, n)
    page.wait_for_function("() => !document.querySelector('#wt-message').innerText", timeout=60_000)
    page.close()


def test_closed_tab_and_rapid_changes_leave_the_server_responsive(app, browser):
    page = _page(browser, app.url)
    page.close()                                  # a closed tab
    page = _page(browser, app.url)
    n, failed = _frame_no(page), app.worker.failed
    for k in range(40):                           # a burst of light changes
        page.evaluate(f"() => window.trame.state.set('rotate_env', {5 * k + 3})")
    _wait_new_frame(page, n)
    assert app.worker.wait_idle(60)
    assert app.worker.failed == failed
    page.wait_for_function("() => document.querySelector('#wt-values').innerText"
                           ".includes('light 198')", timeout=60_000)
    page.close()


def B_diff(a, b):  # noqa: N802 - reads as the probe's difference
    return sum(abs(x - y) for x, y in zip(a, b)) / max(1, len(a))
