"""The review page in Debian's Chromium, driven by Playwright: clicks land where they are made, and are kept.

``.ci/run`` installs Chromium; without it these tests are skipped (the
``chromium_page`` fixture; ``.ci/run`` fails first, so CI never skips them).
"""

import os
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status, distance_to_curve
from kinodigit import load_truth, read_seeds, read_tracks2d, read_trial, write_tracks2d
from kinodigit.review import ReviewServer


@pytest.fixture
def page_on(tracked_trial, chromium_page):
    page, errors = chromium_page
    server = ReviewServer(tracked_trial).start()
    try:
        page.goto(server.url)
        page.wait_for_function("window.kd && window.kd.ready === true", timeout=30_000)
        yield page, tracked_trial, errors
    finally:
        server.stop()


def _settle(page):
    """Wait until every edit the page sent has been answered."""
    page.wait_for_function("window.kd.pending === 0", timeout=30_000)


def _seed(folder, camera, frame, landmark):
    spec = read_trial(folder)
    rows = [(s.x_px, s.y_px) for s in read_seeds(folder, spec) if (s.camera, s.frame, s.landmark) ==
            (camera, frame, landmark)]
    return rows[0] if rows else None


def _goto(page, *, frame, landmark):
    """Camera A (the page opens on it), ``frame`` typed into the frame box, ``landmark`` selected."""
    page.evaluate(f"window.kd.landmark = {landmark}")
    page.fill("#frame", str(frame))
    page.press("#frame", "Enter")
    page.wait_for_function(f"window.kd.frame === {frame}")


@pytest.mark.parametrize("zoom", [1.0, 2.5, 4.0, 8.0])
def test_a_click_lands_in_seeds_csv_within_half_a_pixel_at_any_zoom(page_on, zoom):
    page, folder, errors = page_on
    frame, landmark = 7, 4
    _goto(page, frame=frame, landmark=landmark)
    target = (201.37, 143.81)  # an arbitrary sub-pixel image point
    page.evaluate(f"window.kd.setZoom({zoom}, 200, 150)")
    cx, cy = page.evaluate(f"window.kd.imageToClient({target[0]}, {target[1]})")
    page.mouse.click(cx, cy)
    _settle(page)
    got = _seed(folder, 0, frame, landmark)
    assert got is not None, page.inner_text("#status")
    # the mouse lands on a whole CSS pixel at most 0.5 screen px from the target: 0.5 / zoom image px per axis
    assert_allclose(got, target, rtol=0, atol=0.5 / zoom + 1e-6)
    assert errors == []


def test_undo_two_quick_clicks_reload_and_flagged_stepping(page_on, tmp_path):
    page, folder, errors = page_on
    _goto(page, frame=3, landmark=0)
    page.evaluate("window.kd.setZoom(2, 250, 180)")
    for lm, (x, y) in ((0, (240.2, 170.6)), (1, (262.9, 190.1))):  # two clicks without waiting in between
        page.evaluate(f"window.kd.landmark = {lm}")
        cx, cy = page.evaluate(f"window.kd.imageToClient({x}, {y})")
        page.mouse.click(cx, cy)
    _settle(page)
    assert_allclose(_seed(folder, 0, 3, 0), (240.2, 170.6), atol=0.25)  # 0.5 / zoom 2
    assert_allclose(_seed(folder, 0, 3, 1), (262.9, 190.1), atol=0.25)
    page.keyboard.press("z")  # undo the second
    _settle(page)
    assert _seed(folder, 0, 3, 1) is None and _seed(folder, 0, 3, 0) is not None
    page.keyboard.press("Shift+ArrowRight")  # nudge the selected landmark's click (landmark 1: no click here) ...
    _settle(page)
    page.evaluate("window.kd.landmark = 0")
    page.keyboard.press("Shift+ArrowRight")  # ... and landmark 0's by +0.25 px
    _settle(page)
    x0 = _seed(folder, 0, 3, 0)[0]
    page.reload()
    page.wait_for_function("window.kd && window.kd.ready === true", timeout=30_000)
    shown = page.evaluate("Array.from(window.kd.clicks.entries())")
    spec = read_trial(folder)
    on_disk = {f"{s.camera}/{s.frame}/{s.landmark}": (s.x_px, s.y_px) for s in read_seeds(folder, spec)}
    assert {k: (v["x_px"], v["y_px"]) for k, v in shown} == on_disk
    assert on_disk["0/3/0"][0] == x0
    flagged = page.evaluate("window.kd.flagged")
    assert len(flagged) >= 2
    page.keyboard.press("f")
    page.keyboard.press("f")
    page.wait_for_function(f"window.kd.flagIndex === 1 && window.kd.frame === {flagged[1]['frame']}")
    assert page.evaluate("window.kd.landmark") == flagged[1]["landmark"]
    page.keyboard.press("Shift+F")
    page.wait_for_function(f"window.kd.flagIndex === 0 && window.kd.frame === {flagged[0]['frame']}")
    assert errors == []


def test_retrack_from_a_correction_and_a_click_during_it(page_on):
    page, folder, errors = page_on
    spec = read_trial(folder)
    truth = load_truth(folder)
    T = truth.visible.shape[1]
    path = folder / "out" / "tracks2d.csv"
    xy, score, sigma, status = read_tracks2d(path, spec, T)
    conf = np.isin(status[0], (1, 3))
    k = int(np.argmax(conf.sum(axis=0)))
    f = 12
    xy[0, f:, k] += (4.0, -3.0)  # a mistrack from frame f on
    write_tracks2d(path, spec, xy, score, sigma, status)
    page.reload()
    page.wait_for_function("window.kd && window.kd.ready === true", timeout=30_000)
    before = path.read_text().splitlines()
    _goto(page, frame=f, landmark=k)
    page.evaluate(f"window.kd.setZoom(6, {truth.points2d_px[0, f, k, 0]}, {truth.points2d_px[0, f, k, 1]})")
    cx, cy = page.evaluate(f"window.kd.imageToClient({truth.points2d_px[0, f, k, 0]}, {truth.points2d_px[0, f, k, 1]})")
    page.mouse.click(cx, cy)
    page.keyboard.press("r")  # re-track, and at once a click on another landmark at another frame
    other = (k + 1) % 23
    page.evaluate(f"window.kd.landmark = {other}")
    cx2, cy2 = page.evaluate(f"window.kd.imageToClient({truth.points2d_px[0, f, k, 0] + 3}, "
                             f"{truth.points2d_px[0, f, k, 1] + 2})")
    page.mouse.click(cx2, cy2)
    page.wait_for_function("window.kd.job && window.kd.job.state !== 'running' && window.kd.pending === 0",
                           timeout=60_000)
    assert page.evaluate("window.kd.job.state") == "done", page.evaluate("window.kd.job")
    assert _seed(folder, 0, f, other) is not None  # the click made during the re-track is saved
    after = path.read_text().splitlines()
    changed = [after[i].split(",") for i, (a, b) in enumerate(zip(before, after)) if a != b]
    assert changed and {(r[0], r[2]) for r in changed} == {("A", spec.landmarks[k])}
    assert min(int(r[1]) for r in changed) == f  # only from the corrected frame on
    new_xy, _, _, new_st = read_tracks2d(path, spec, T)
    ok = truth.visible[0, f:, k] & np.isin(new_st[0, f:, k], (1, 2, 3))
    assert ok.sum() >= 5
    assert np.max(np.hypot(*(new_xy[0, f:, k] - truth.points2d_px[0, f:, k])[ok].T)) < 0.5
    assert errors == []


def test_screenshot_of_the_page(page_on):
    """Saved for a person to look at: in ``KINODIGIT_SCREENSHOT_DIR`` if set (``docs/images`` in the README).

    Zoomed on a landmark both cameras track at that frame, so its epipolar
    curve from camera B is drawn; the curve passes through the landmark.
    """
    page, folder, errors = page_on
    spec = read_trial(folder)
    truth = load_truth(folder)
    _, _, _, st = read_tracks2d(folder / "out" / "tracks2d.csv", spec, truth.visible.shape[1])
    t = 10
    both = np.flatnonzero(np.isin(st[0, t], (1, 3)) & np.isin(st[1, t], (1, 3)))
    k = int(both[np.argmin(np.abs(both - 9))])  # near the arm
    _goto(page, frame=t, landmark=k)
    page.wait_for_function("window.kd.curves.length === 1", timeout=10_000)
    p = page.evaluate(f"window.kd.pointOf(0, {t}, {k})")
    curve = np.array(page.evaluate("window.kd.curves[0].points"))
    # true calibration; both tracks within ~0.1 px of the truth, so the point is within a pixel of the curve
    assert distance_to_curve((p["x"], p["y"]), curve) < 1.0
    page.evaluate(f"window.kd.setZoom(3.5, {p['x']}, {p['y']})")
    page.mouse.move(*page.evaluate(f"window.kd.imageToClient({p['x'] + 1.2}, {p['y'] - 0.7})"))
    page.wait_for_timeout(300)
    out = Path(os.environ.get("KINODIGIT_SCREENSHOT_DIR", folder))
    out.mkdir(parents=True, exist_ok=True)
    shot = page.screenshot(path=str(out / "review.png"))
    assert shot[:8] == b"\x89PNG\r\n\x1a\n" and len(shot) > 50_000
    assert errors == []


def test_two_tabs_on_one_click(page_on):
    """Tab 2 clicks where tab 1 clicked since tab 2 loaded: refused, shown, reloaded; its next click is saved."""
    page, folder, errors = page_on
    page2 = page.context.browser.new_page(viewport={"width": 1280, "height": 860})
    page2.goto(page.url)
    page2.wait_for_function("window.kd && window.kd.ready === true", timeout=30_000)
    for p in (page, page2):
        _goto(p, frame=4, landmark=2)
    cx, cy = page.evaluate("window.kd.imageToClient(200.5, 150.5)")
    page.mouse.click(cx, cy)
    _settle(page)
    assert_allclose(_seed(folder, 0, 4, 2), (200.5, 150.5), atol=0.5)
    cx, cy = page2.evaluate("window.kd.imageToClient(230.5, 160.5)")
    page2.mouse.click(cx, cy)
    _settle(page2)
    assert "changed in another tab" in page2.inner_text("#status")
    assert_allclose(_seed(folder, 0, 4, 2), (200.5, 150.5), atol=0.5)  # tab 1's click is kept
    shown = page2.evaluate("window.kd.clicks.get('0/4/2')")
    assert_allclose((shown["x_px"], shown["y_px"]), _seed(folder, 0, 4, 2))  # tab 2 now shows it
    page2.mouse.click(cx, cy)  # clicked again, on what it now shows: saved
    _settle(page2)
    assert_allclose(_seed(folder, 0, 4, 2), (230.5, 160.5), atol=0.5)
    page.keyboard.press("z")  # tab 1's undo would undo tab 2's edit: refused
    _settle(page)
    assert "made in another tab" in page.inner_text("#status")
    assert_allclose(_seed(folder, 0, 4, 2), (230.5, 160.5), atol=0.5)
    page2.close()
    # Chromium logs the refused request itself (409) as a console error; nothing else may be logged
    assert [e for e in errors if "status of 409" not in e] == []


def test_e_marks_the_click_estimated_in_seeds_csv_and_again_makes_it_a_key_frame(page_on):
    page, folder, errors = page_on
    spec = read_trial(folder)

    def status_on_disk(frame, landmark):
        return {(s.frame, s.landmark): s.status for s in read_seeds(folder, spec) if s.camera == 0}.get(
            (frame, landmark))

    _goto(page, frame=6, landmark=5)
    assert status_on_disk(6, 5) is None
    page.evaluate("document.activeElement.blur()")  # keys typed into the frame box are the box's
    page.keyboard.press("e")  # no click here yet: nothing saved, and the page says why
    _settle(page)
    assert "no click of" in page.inner_text("#status") and status_on_disk(6, 5) is None
    cx, cy = page.evaluate("window.kd.imageToClient(210.5, 140.5)")
    page.mouse.click(cx, cy)
    page.keyboard.press("e")  # at once: sent after the click, in order
    _settle(page)
    assert status_on_disk(6, 5) == int(Status.ESTIMATED), page.inner_text("#status")
    assert "estimated" in (folder / "seeds.csv").read_text()
    assert page.evaluate("window.kd.pointOf(0, 6, 5).status") == "estimated"
    assert "is estimated" in page.inner_text("#status")
    page.keyboard.press("e")  # again: a key frame (landmark 5 has its seed in camera A already)
    _settle(page)
    assert status_on_disk(6, 5) == int(Status.CORRECTED)
    page.keyboard.press("z")  # undo: estimated again
    _settle(page)
    assert status_on_disk(6, 5) == int(Status.ESTIMATED)
    page.reload()
    page.wait_for_function("window.kd && window.kd.ready === true", timeout=30_000)
    assert page.evaluate("window.kd.clicks.get('0/6/5').status") == "estimated"
    legend = page.inner_text("#legend")
    assert "estimated" in legend
    assert page.evaluate("getComputedStyle(document.querySelector('#legend [data-status=estimated]')).borderStyle") \
        == "dashed"
    assert errors == []
