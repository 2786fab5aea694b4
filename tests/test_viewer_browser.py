"""``tooluse view`` in a real browser (issue 20): Debian's Chromium, headless, software WebGL, opens
the viewer's page for a short push trial; the screenshots must show the scene (not blank, the
robot's grey and the block's blue present) and two times on the timeline must look different.

The screenshots are written to ``$TOOLUSE_VIEWER_SHOTS`` when it is set (docs/viewer.md's pictures
come from this run: ``TOOLUSE_VIEWER_SHOTS=docs/images pytest -m '' tests/test_viewer_browser.py``).
Skipped when ``chromium`` is not installed (``.ci/run`` installs it).
"""

from __future__ import annotations

import io
import os
import time
from pathlib import Path

import numpy as np
import pytest

from _browser import Browser, chromium

if chromium() is None:
    pytest.skip("chromium is not installed (apt-get install chromium)", allow_module_level=True)

#: the browser window; the viewer's panel takes its right-hand side (the 3-D canvas is left of it)
SIZE = (1200, 800)
CANVAS_W = 850
#: the push task's block (0.2, 0.4, 0.9) and the UR5e's links (0.6, 0.6, 0.65) as lit in the page
BLUE_MIN_PIXELS = 150
GREY_MIN_PIXELS = 3000


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def blue_pixels(img: np.ndarray) -> int:
    """Pixels of the block's blue in the canvas."""
    r, g, b = (img[:, :CANVAS_W, k] for k in range(3))
    return int(((b > 120) & (b > r + 70) & (b > g + 40)).sum())


def grey_pixels(img: np.ndarray) -> int:
    """Pixels of the robot's bluish grey in the canvas (the grid and the white background are
    neutral and lighter; the table is brown)."""
    r, g, b = (img[:, :CANVAS_W, k] for k in range(3))
    return int(((r > 60) & (r < 200) & (np.abs(g - r) <= 6) & (b - r >= 3) & (b - r <= 25)).sum())


def _dismiss_notifications(browser: Browser) -> None:
    browser.evaluate("document.querySelectorAll('.mantine-Notification-closeButton, .mantine-Notification-root button')"
                     ".forEach(b => b.click())")


def shoot(rec, times: list[float], names: list[str] | None = None, settle_s: float = 1.0) -> list[np.ndarray]:
    """Serve ``rec`` (:func:`tooluse.core.recording.viewer.serve`), open it in headless Chromium and
    take a screenshot at each of ``times`` (moving the timeline as its slider does); saved as
    ``names`` under ``$TOOLUSE_VIEWER_SHOTS`` when that is set."""
    from tooluse.core.recording.viewer import _free_port, serve

    viewer = serve(rec, port=_free_port(), t=times[0])
    out = []
    try:
        with Browser(*SIZE) as b:
            b.open(viewer.url)
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:  # until the scene has arrived and is drawn
                time.sleep(0.5)
                if grey_pixels(_pixels(b.screenshot())) > GREY_MIN_PIXELS:
                    break
            _dismiss_notifications(b)
            for k, t in enumerate(times):
                if k:
                    viewer.set_time(t)
                time.sleep(settle_s)
                png = b.screenshot()
                out.append(_pixels(png))
                where = os.environ.get("TOOLUSE_VIEWER_SHOTS")
                if where and names:
                    Path(where).mkdir(parents=True, exist_ok=True)
                    (Path(where) / names[k]).write_bytes(png)
    finally:
        viewer.close()
    return out


@pytest.fixture(scope="module")
def push_recording(recorded_push):
    """The recorded push trial of conftest.py (``tooluse eval --task push --trials 1 --record``)."""
    from tooluse.core.recording import load_recording

    rec = load_recording(recorded_push / "push.rec")
    assert rec.figures["success"] is True
    return rec


def test_the_viewer_page_renders_the_push_trial_and_the_timeline_moves_it(push_recording):
    t0 = time.perf_counter()
    T = push_recording.duration_s()
    first, last = shoot(push_recording, [0.0, T], ["viewer-push-start.png", "viewer-push-end.png"])
    took = time.perf_counter() - t0
    for img in (first, last):
        assert img[:, :CANVAS_W].std() > 20, "the canvas is blank"
        assert grey_pixels(img) > GREY_MIN_PIXELS, grey_pixels(img)
        assert blue_pixels(img) > BLUE_MIN_PIXELS, blue_pixels(img)
    moved = np.abs(first[:, :CANVAS_W] - last[:, :CANVAS_W]).max(axis=2) > 40
    assert moved.sum() > 2000, moved.sum()  # the arm and the block moved between the two times
    assert took < 45, took
    print(f"browser test: {took:.1f} s")  # noqa: T201  (the figure in docs/status/i20.md)


@pytest.mark.slow
def test_cut_and_a_taamp_plan_render_for_the_docs(tmp_path):
    """docs/viewer.md's pictures of a cut trial and a TAAMP plan (slow: a cut trial and planning)."""
    from tooluse.core.evaluation import evaluate_task
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.core.recording import load_recording
    from tooluse.plugins.planners.record import plan_and_record
    from tooluse.plugins.planners.scenes import make_scene

    pm = get_plugin_manager()
    robot = pm.objects("robots")["ur5e"].create()
    evaluate_task(pm.objects("tasks")["cut"], robot, None, 1, 0, "method", record=lambda i: tmp_path / "cut.rec")
    cut = load_recording(tmp_path / "cut.rec")
    func = next(s for s in cut.spans if s.label == "functional")
    shots = shoot(cut, [func.t0, cut.duration_s()], ["viewer-cut-contact.png", "viewer-cut-end.png"])
    assert all(img[:, :CANVAS_W].std() > 20 for img in shots)
    res = plan_and_record(make_scene("constrained1-tool", "iiwa"), "taamp", 120.0, 0, str(tmp_path / "plan.rec"))
    assert res.status == "solved"
    plan = load_recording(tmp_path / "plan.rec")
    push = next(s for s in plan.spans if s.label.startswith("push"))
    shots = shoot(plan, [push.t0, plan.duration_s()], ["viewer-plan-push.png", "viewer-plan-end.png"])
    assert all(img[:, :CANVAS_W].std() > 20 for img in shots)
    assert np.abs(shots[0] - shots[1]).max(axis=2).__gt__(40).sum() > 2000
