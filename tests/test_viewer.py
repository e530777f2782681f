"""The report's live view in a real browser: Debian's chromium, headless, driven by playwright,
drawing with WebGL2 on llvmpipe (ANGLE on EGL). The test opens the tiny tune's report, picks
a variant by clicking its point on the plot, stops the clock at the report's frame and
compares the canvas's pixels with the C render of that variant."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

sync_api = pytest.importorskip("playwright.sync_api")

from helpers import copy_tune  # noqa: E402
from shd_lang.rules.schedule import Schedule  # noqa: E402
from shd_lang.scene import Scene, compile_scene  # noqa: E402
from shd_lang.variant import Choice, variant  # noqa: E402
from shd_render.frame import Frame, render  # noqa: E402

CHROMIUM_FLAGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=gl-egl",
                  "--ignore-gpu-blocklist", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def browser():
    exe = shutil.which("chromium")
    if exe is None:
        pytest.skip("needs Debian's chromium (apt-get install chromium)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_FLAGS)
        yield b
        b.close()


def test_the_live_view_draws_the_chosen_variant_as_the_c_backend_does(browser, tiny_tune_master,
                                                                     tmp_path):
    d = copy_tune(tiny_tune_master, tmp_path / "tune")
    data = json.loads((d / "frontier.json").read_text())
    page = browser.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto((d / "report.html").as_uri())
    page.wait_for_function("window.shdViewer !== undefined")
    page.evaluate("window.shdViewer.ready")
    assert not errors, errors
    ours = [v for v in data["ours"] if v.get("ok") and v.get("glsl")]
    pick = ours[-1]  # the slowest, most accurate member: not the star the view starts on
    page.click(f'#shd-viewer circle.pt[data-key="ours-{pick["id"]}"]')
    page.wait_for_function(f'window.shdViewer.selected() === "ours-{pick["id"]}"')
    page.evaluate("window.shdViewer.ready")
    t = data["frame"]["time_frame"]
    page.evaluate(f"window.shdViewer.play(false); window.shdViewer.setTime({t})")
    w, h = page.evaluate("window.shdViewer.size()")
    # a variant's load is asynchronous: wait until its caption names it
    page.wait_for_function(f'document.getElementById("shd-ours-cap").textContent.startsWith('
                           f'{json.dumps(pick["label"])})')
    page.evaluate(f"window.shdViewer.setTime({t})")
    got = np.array(page.evaluate("window.shdViewer.pixels('ours')"), dtype=np.float64)
    got = got.reshape(h, w, 4)[::-1, :, :3] / 255.0  # GL's rows start at the bottom
    page.screenshot(path=str(tmp_path / "report.png"), full_page=True)

    bound = compile_scene(data["shader"], Scene(data["scene"]["geometry"],
                                                data["scene"]["parallax"]))
    schedule = Schedule.from_json(json.loads((d / pick["schedule"]).read_text()))
    v = variant(bound.dag, bound.binding, Choice.smooth(schedule))
    want = np.clip(render(v, Frame(w, h, t, data["frame"]["paths"][0]), "c").image, 0, 1)
    diff = np.abs(got - np.round(want * 255) / 255)
    far = diff.max(axis=2) > 2.5 / 255
    # float32 against double: a sample or pixel within float32's rounding of an edge (near the
    # horizon) may flip side (results/glsl/agreement.md). At most one pixel in 500 may differ,
    # so a wrong variant, orientation or t still fails
    assert far.sum() <= far.size // 500, (f"{far.sum()} of {far.size} pixels differ by more than 2.5/255 "
                            f"(max {diff.max() * 255:.1f}/255) for {pick['label']} "
                            f"{pick.get('genes')}; first at {np.argwhere(far)[:3].tolist()}")
    assert (tmp_path / "report.png").stat().st_size > 0
