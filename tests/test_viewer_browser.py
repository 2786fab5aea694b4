"""``tooluse view`` in a real browser (issue 20): Debian's Chromium, headless, software WebGL, opens
the viewer's page for a short push trial; the screenshots must show the scene (not blank, the
robot's grey and the block's blue present) and two times on the timeline must look different. Then
the player page (the offline HTML the reports link): the components marked on its timeline where
viser's slider has them, seeking by a mark moves the scene there; a crowded timeline's labels do not
overlap.

The screenshots are written to ``$TOOLUSE_VIEWER_SHOTS`` when it is set (docs/viewer.md's pictures
come from this run: ``TOOLUSE_VIEWER_SHOTS=docs/images pytest -m '' tests/test_viewer_browser.py``).
Skipped when ``chromium`` is not installed (``.ci/run`` installs it).
"""

from __future__ import annotations

import io
import json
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


def _save_shot(png: bytes, name: str | None) -> None:
    where = os.environ.get("TOOLUSE_VIEWER_SHOTS")
    if where and name:
        Path(where).mkdir(parents=True, exist_ok=True)
        (Path(where) / name).write_bytes(png)


def shoot_in(b: Browser, rec, times: list[float], names: list[str] | None = None, settle_s: float = 1.0) -> list[np.ndarray]:
    """Serve ``rec`` (:func:`tooluse.core.recording.viewer.serve`), open it in the headless Chromium ``b``
    and take a screenshot at each of ``times`` (moving the timeline as its slider does); saved as
    ``names`` under ``$TOOLUSE_VIEWER_SHOTS`` when that is set."""
    from tooluse.core.recording.viewer import _free_port, serve

    viewer = serve(rec, port=_free_port(), t=times[0])
    out = []
    try:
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
            _save_shot(png, names[k] if names else None)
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


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium for the module's tests (started once: about 1-2 s)."""
    with Browser(*SIZE) as b:
        yield b


def test_the_viewer_page_renders_the_push_trial_and_the_timeline_moves_it(push_recording, browser):
    t0 = time.perf_counter()
    T = push_recording.duration_s()
    first, last = shoot_in(browser, push_recording, [0.0, T], ["viewer-push-start.png", "viewer-push-end.png"])
    took = time.perf_counter() - t0
    for img in (first, last):
        assert img[:, :CANVAS_W].std() > 20, "the canvas is blank"
        assert grey_pixels(img) > GREY_MIN_PIXELS, grey_pixels(img)
        assert blue_pixels(img) > BLUE_MIN_PIXELS, blue_pixels(img)
    moved = np.abs(first[:, :CANVAS_W] - last[:, :CANVAS_W]).max(axis=2) > 40
    assert moved.sum() > 2000, moved.sum()  # the arm and the block moved between the two times
    assert took < 45, took
    print(f"browser test: {took:.1f} s")  # noqa: T201  (the figure in docs/status/i20.md)


def _open_player(b: Browser, rec, path: Path) -> float:
    """Write ``rec``'s player page to ``path`` (:func:`~tooluse.core.recording.viewer.export_html`),
    open it and wait until its marked timeline is laid over viser's bar; returns the seconds taken."""
    from tooluse.core.recording.viewer import export_html

    t0 = time.perf_counter()
    export_html(rec, path)
    b.open(path.resolve().as_uri())
    deadline = time.monotonic() + 30
    while b.evaluate("document.querySelectorAll('.tooluse-mark').length") != len(rec.spans):
        assert time.monotonic() < deadline, "the player page's timeline marks did not appear"
        time.sleep(0.3)
    _dismiss_notifications(b)
    return time.perf_counter() - t0


_MARKS_JS = """JSON.stringify({track: (r => [r.left, r.width])(document.querySelector('.mantine-Slider-track')
  .getBoundingClientRect()), marks: [...document.querySelectorAll('.tooluse-mark')].map(e => ({label: e.dataset.label,
  t0: +e.dataset.t0, left: e.getBoundingClientRect().left, title: e.title})),
  labels: [...document.querySelectorAll('.tooluse-mark-label')].map(e => (r => ({text: e.textContent,
  t0: +e.dataset.t0, box: [r.left, r.top, r.right, r.bottom]}))(e.getBoundingClientRect()))})"""


def _seek_by_mark(b: Browser, label: str, settle_s: float = 0.8) -> tuple[np.ndarray, float]:
    """Click the player timeline's mark of ``label`` (its first); the picture and the player's time after."""
    assert b.evaluate(f"(m => m ? (m.click(), true) : false)(document.querySelector('.tooluse-mark[data-label=\"{label}\"]'))")
    time.sleep(settle_s)
    return _pixels(b.screenshot()), float(b.evaluate("toolusePlayerTime()"))


def test_the_player_pages_timeline_marks_the_components_and_seeks_by_them(push_recording, browser, tmp_path):
    """The player page (``tooluse view FILE --html``, the reports' links): the trial's components are
    marked over viser's playback bar where the slider has their start times, labelled, and a click on
    a mark moves the scene to that time and holds it there."""
    took = _open_player(browser, push_recording, tmp_path / "push.html")
    got = json.loads(browser.evaluate(_MARKS_JS))
    T = push_recording.duration_s()
    (x0, w), spans = got["track"], push_recording.spans
    assert [m["label"] for m in got["marks"]] == [s.label for s in spans]
    for m, s in zip(got["marks"], spans):  # each mark where viser's slider has its start
        assert abs(m["left"] - (x0 + w * s.t0 / T)) < 2.0, (m, s)
    assert {lab["text"] for lab in got["labels"]} == {"prep", "contact", "function", "finish", "settle"}
    start, t_start = _seek_by_mark(browser, "preparation")
    time.sleep(0.7)
    held = _pixels(browser.screenshot())  # 0.7 s later: the arm moves fast in the preparation, unless paused
    end, t_end = _seek_by_mark(browser, "settle")
    _save_shot(browser.screenshot(), "player-push-settle.png")
    settle = next(s for s in spans if s.label == "settle")
    assert t_start == pytest.approx(0.0, abs=0.06) and t_end == pytest.approx(settle.t0, abs=0.06)
    view = (slice(0, 700), slice(0, CANVAS_W))  # the scene, above the bar and left of the figures
    for img in (start, end):
        assert img[view].std() > 20 and grey_pixels(img) > GREY_MIN_PIXELS and blue_pixels(img) > BLUE_MIN_PIXELS
    moved = np.abs(start[view] - end[view]).max(axis=2) > 40
    assert moved.sum() > 2000, moved.sum()  # the mark moved the arm and the block
    still = np.abs(start[view] - held[view]).max(axis=2) > 40
    assert still.sum() < 200, still.sum()  # and the playback stayed there (paused at the mark)
    print(f"player page: {took:.1f} s to write, load and mark")  # noqa: T201


def test_crowded_timelines_stagger_their_labels_without_overlap(browser, tmp_path):
    """A plan's many short actions (40 spans, some 1 % of the timeline long): the labels go on rows so
    that no two overlap; those with no room are left out and their marks keep the label as a tooltip."""
    from tooluse.core.recording import Recorder
    from tooluse.core.recording._player import ROWS
    from tooluse.core.sim import World

    w = World(kinematic=True)
    try:
        box = w.add_box("box", (0.05, 0.05, 0.05), np.eye(4))
        rec = Recorder("plan", "crowded", rate_hz=None, contacts=False)
        rng = np.random.default_rng(0)
        t = 0.0
        for k in range(40):
            for _ in range(int(rng.integers(1, 6))):
                t += 0.05
                w.client.resetBasePositionAndOrientation(box, (0.3 + 0.005 * k, 0.0, 0.05), (0, 0, 0, 1))
                rec.sample(w, t, f"push thing{k}", force=True)
        crowded = rec.recording()
    finally:
        w.close()
    _open_player(browser, crowded, tmp_path / "crowded.html")
    got = _labels_do_not_overlap(browser)
    assert 1 < len(got["labels"]) < len(crowded.spans)  # some labelled, some left to their tooltips
    assert len({round(lab["box"][1]) for lab in got["labels"]}) == ROWS  # on several rows


def _labels_do_not_overlap(b: Browser) -> dict:
    """Check the player timeline's labels: no two overlap, every mark has its tooltip; the marks."""
    got = json.loads(b.evaluate(_MARKS_JS))
    boxes = [lab["box"] for lab in got["labels"]]
    for i, p in enumerate(boxes):
        for q in boxes[i + 1:]:
            assert p[2] <= q[0] or q[2] <= p[0] or p[3] <= q[1] or q[3] <= p[1], (p, q)  # no two overlap
    assert all(m["title"].startswith(m["label"]) for m in got["marks"])  # every mark's tooltip
    return got


@pytest.mark.slow
def test_cut_and_a_taamp_plan_render_for_the_docs(tmp_path, browser):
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
    shots = shoot_in(browser, cut, [func.t0, cut.duration_s()], ["viewer-cut-contact.png", "viewer-cut-end.png"])
    assert all(img[:, :CANVAS_W].std() > 20 for img in shots)
    res = plan_and_record(make_scene("constrained1-tool", "iiwa"), "taamp", 120.0, 0, str(tmp_path / "plan.rec"))
    assert res.status == "solved"
    plan = load_recording(tmp_path / "plan.rec")
    push = next(s for s in plan.spans if s.label.startswith("push"))
    shots = shoot_in(browser, plan, [push.t0, plan.duration_s()], ["viewer-plan-push.png", "viewer-plan-end.png"])
    assert all(img[:, :CANVAS_W].std() > 20 for img in shots)
    assert np.abs(shots[0] - shots[1]).max(axis=2).__gt__(40).sum() > 2000
    _open_player(browser, plan, tmp_path / "plan.html")  # the plan's player page: its actions on the timeline
    img, t = _seek_by_mark(browser, push.label)
    _save_shot(browser.screenshot(), "player-plan-push.png")
    assert t == pytest.approx(push.t0, abs=0.06) and img[:700, :CANVAS_W].std() > 20
    _labels_do_not_overlap(browser)
