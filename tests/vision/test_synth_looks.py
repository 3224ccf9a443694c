"""The matrix of looks: each look does what it claims, the truth stays exact, the defaults did not change."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import look_at_camera, project
from vision.frames import open_frames
from vision.synth import (
    LANDMARKS,
    LOOKS,
    MARKER_KINDS,
    MID_GREY,
    SEGMENTS,
    VISIBLE_EXPOSURE,
    SynthSettings,
    body_positions,
    body_segments,
    body_velocities,
    build_cameras,
    clothing_albedo,
    draw_body,
    draw_marker,
    feature_exposure,
    frame_times_s,
    illumination,
    look_settings,
    marker_exposure,
    marker_radii_px,
    marker_styles,
    render_background,
    render_calibration_image,
    render_frame,
    render_synthetic_trial,
    subframe_positions,
)

IDX = {name: k for k, name in enumerate(LANDMARKS)}
# Half the default scale (markers ~5 px in radius), the whole athlete in view.
BASE = SynthSettings(image_size=(384, 288), focal_px=6400.0)
FRAMES = (40, 100)


@pytest.fixture(scope="module")
def scene():
    cams = build_cameras(BASE)
    x = body_positions(frame_times_s(BASE))
    backgrounds = [render_background(cam, BASE) for cam in cams]

    def render(settings, c, f):
        return render_frame(x[f], cams[c], settings, background=backgrounds[c], frame_index=f, camera_index=c)

    return cams, x, render


def _window(img, c, half):
    h = int(math.ceil(half)) + 2
    x0, y0 = int(round(c[0])) - h, int(round(c[1])) - h
    ys, xs = np.mgrid[y0 : y0 + 2 * h + 1, x0 : x0 + 2 * h + 1].astype(float)
    win = img[y0 : y0 + 2 * h + 1, x0 : x0 + 2 * h + 1].astype(float)
    return xs, ys, np.where(np.hypot(xs - c[0], ys - c[1]) <= half, win, 0.0)


def _centroid(img, c, half):
    xs, ys, w = _window(img, c, half)
    return np.array([(w * xs).sum() / w.sum(), (w * ys).sum() / w.sum()])


def _isolated(q, reach, k):
    """Landmark ``k``'s window (``reach[k]``) meets no other marker (``reach`` of each)."""
    d = np.hypot(*(q - q[k]).T)
    return bool(np.all((d > reach[k] + reach) | (np.arange(len(q)) == k)))


def _marker_only(render, settings, c, f):
    """Frame minus the same frame with every marker a dark disc of the same size: the marker alone.

    Everything else (body, background, noise) is the same in both renders and
    cancels, so the difference is the marker's own, point-symmetric, drawing.
    """
    a, exposure = render(settings, c, f)
    b, _ = render(settings.replace(marker_kind="dark", marker_kinds_vary=False), c, f)
    return a.astype(float) - b.astype(float), exposure


def _centre_errors(scene, settings, *, bloom_px=0.0):
    cams, x, render = scene
    errors = []
    for c, cam in enumerate(cams):
        for f in FRAMES:
            diff, exposure = _marker_only(render, settings, c, f)
            q = project(x[f], cam)
            r = marker_radii_px(x[f], cam, marker_radius_m=settings.marker_radius_m)
            half = r + 1.5 + bloom_px
            for k in np.flatnonzero(exposure > 0.999):
                if _isolated(q, half + 1.0, k):
                    errors.append(np.hypot(*(_centroid(diff, q[k], half[k]) - q[k])))
    assert len(errors) >= 12
    return np.array(errors)


# --- the defaults are today's look ----------------------------------------------------------------------------
# The looks were added without changing the default render: the test first compared hashes of renders made at
# the looks branch's starting commit 52b612a. Hashes of floating-point work are one machine's bytes (numpy's
# vectorised sin/exp differ in the last bit between CPUs: on another machine every hash differed, the truth's
# positions too, with the renderer unchanged), so the reference is now the render itself, stored in
# tests/data/synth_default_look.npz (written at 2f8641b, whose renderer passed those hashes on the machine they
# were made on; how: the docstring of _render_parts), and compared within rounding.
REFERENCE_SETTINGS = SynthSettings(image_size=(96, 72), fps=25.0, duration_s=0.04)
VARIANT_SETTINGS = REFERENCE_SETTINGS.replace(bit_depth=16, seed=3, limb_girth=1.5)
REFERENCE = Path(__file__).resolve().parents[1] / "data" / "synth_default_look.npz"
_NEW_TRUTH = ("kind", "marker_kind", "time_offsets_s", "scan_params", "scan_exposure", "points2d_camera_px")


def _render_parts(s: SynthSettings) -> list:
    """Every camera's calibration image and frames (with their exposures), in that order (the background is in them).

    The reference was written with::

        arrs = {f"default_{i}": x for i, x in enumerate(_render_parts(REFERENCE_SETTINGS))}
        arrs.update({f"variant_{i}": x for i, x in enumerate(_render_parts(VARIANT_SETTINGS))})
        arrs.update({f"truth_{k}": v for k, v in _truth_parts(folder, REFERENCE_SETTINGS).items()})
        np.savez_compressed(REFERENCE, **arrs)
    """
    cams = build_cameras(s)
    x = body_positions(frame_times_s(s))
    out = []
    for c, cam in enumerate(cams):
        bg = render_background(cam, s)
        cal, _ = render_calibration_image(cam, s, background=bg, camera_index=c)
        out.append(cal)
        for f in range(s.n_frames):
            out += list(render_frame(x[f], cam, s, background=bg, frame_index=f, camera_index=c))
    return out


def _truth_parts(folder, s: SynthSettings) -> dict:
    """The truth of a rendered trial but the arrays the looks and the scanner added."""
    render_synthetic_trial(folder, s)
    with np.load(Path(folder) / "truth" / "truth.npz", allow_pickle=False) as z:
        return {k: z[k] for k in sorted(z.files) if k not in _NEW_TRUTH}


def _assert_same_render(got, want, what: str):
    assert got.dtype == want.dtype and got.shape == want.shape, what
    if np.issubdtype(want.dtype, np.integer) or want.dtype == bool:
        # a pixel whose value falls within rounding of a quantisation step may land one level apart; a change of
        # the renderer moves many pixels by many levels
        diff = np.abs(got.astype(np.int64) - want.astype(np.int64))
        assert diff.max() <= 1 and (diff > 0).mean() <= 0.002, (what, int(diff.max()), float((diff > 0).mean()))
    else:
        # float work differs in the last bits between machines; 1e-9 relative is far below any rendering change
        assert_allclose(got, want, rtol=1e-9, atol=1e-9, err_msg=what)


def test_default_look_renders_as_before(tmp_path):
    with np.load(REFERENCE, allow_pickle=False) as ref:
        stored = {k: ref[k] for k in ref.files}
    for prefix, s in (("default", REFERENCE_SETTINGS), ("variant", VARIANT_SETTINGS)):
        parts = _render_parts(s)
        assert len(parts) == sum(k.startswith(prefix + "_") for k in stored)
        for i, got in enumerate(parts):
            _assert_same_render(np.asarray(got), stored[f"{prefix}_{i}"], f"{prefix}_{i}")
    truth = _truth_parts(tmp_path, REFERENCE_SETTINGS)
    assert sorted(truth) == sorted(k[len("truth_"):] for k in stored if k.startswith("truth_"))
    for k, v in truth.items():
        if np.issubdtype(v.dtype, np.number) or v.dtype == bool:
            _assert_same_render(v, stored[f"truth_{k}"], f"truth {k}")  # positions, projections, visibility
        else:
            assert np.array_equal(v, stored[f"truth_{k}"]), k
    # the new arrays say "no look" and "no scanner" here
    with np.load(tmp_path / "truth" / "truth.npz", allow_pickle=False) as z:
        assert z["kind"].tolist() == ["marker"] * 23 and z["marker_kind"].tolist() == ["ring"] * 23
        assert not z["time_offsets_s"].any() and np.array_equal(z["points2d_camera_px"], z["points2d_px"])
        assert np.all(z["scan_exposure"] == 1.0)


def test_the_look_table():
    assert {"ring", "disc", "retro", "mixed", "markerless", "blur", "jpeg", "grain", "lowcontrast", "small",
            "occlusion", "crowd"} <= set(LOOKS)
    assert dict(LOOKS["ring"]) == {}
    for name in LOOKS:
        s = look_settings(name)
        assert isinstance(s, SynthSettings) and s != SynthSettings() or name == "ring"
    with pytest.raises(TypeError):
        LOOKS["disc"]["marker_kind"] = "ring"  # read-only
    with pytest.raises(ValueError, match="name"):
        look_settings("sepia")


@pytest.mark.parametrize("field, value, kind", [
    ("marker_kind", "square", ValueError), ("clothing", "suit", ValueError), ("background", "sky", ValueError),
    ("codec", "avc1", ValueError), ("jpeg_quality", 101, ValueError), ("jpeg_quality", 1.5, TypeError),
    ("exposure_s", 0.02, ValueError), ("grain", -0.1, ValueError), ("contrast", 0.0, ValueError),
    ("lighting", 1.0, ValueError), ("flicker", 0.5, ValueError), ("markers", "no", TypeError),
    ("marker_kinds_vary", 1, TypeError),
])
def test_look_fields_are_validated(field, value, kind):
    with pytest.raises(kind, match=field):
        SynthSettings(**{field: value})


def test_look_fields_that_cannot_go_together():
    with pytest.raises(ValueError, match="jpeg_quality"):
        SynthSettings(jpeg_quality=50, bit_depth=16)
    with pytest.raises(ValueError, match="codec"):
        SynthSettings(codec="FFV1", bit_depth=16)
    with pytest.raises(ValueError, match="markerless"):
        SynthSettings(markers=False, marker_kind="disc")


# --- markers: kinds, sizes, contrasts; centres where the truth says -------------------------------------------
def test_trial_images_agree_with_the_truth_at_marker_centres(tmp_path):
    """Centroid of each isolated marker in the written PNGs against truth.npz (median < 0.05 px)."""
    s = BASE.replace(fps=5.0, duration_s=0.8, marker_kind="disc")
    a = render_synthetic_trial(tmp_path / "disc", s)
    b = render_synthetic_trial(tmp_path / "dark", s.replace(marker_kind="dark"))
    with np.load(a.out_dir / "truth" / "truth.npz", allow_pickle=False) as z:
        pts, exposure, radius = z["points2d_px"], z["exposure"], z["marker_radius_px"]
        assert z["marker_kind"].tolist() == ["disc"] * 23
    errors = []
    for c in range(2):
        for f in (2, 4):
            diff = (cv2.imread(str(a.frame_path(c, f)), cv2.IMREAD_UNCHANGED).astype(float)
                    - cv2.imread(str(b.frame_path(c, f)), cv2.IMREAD_UNCHANGED))
            for k in np.flatnonzero(exposure[c, f] > 0.999):
                if _isolated(pts[c, f], radius[c, f] + 2.5, k):
                    errors.append(np.hypot(*(_centroid(diff, pts[c, f, k], radius[c, f, k] + 1.5) - pts[c, f, k])))
    assert len(errors) >= 12 and np.median(errors) < 0.05 and max(errors) < 0.1


@pytest.mark.parametrize("look, bloom_px", [("ring", 0.0), ("disc", 0.0), ("retro", 8.0)])
def test_every_marker_kind_is_centred_on_its_landmark(scene, look, bloom_px):
    errors = _centre_errors(scene, look_settings(look, base=BASE), bloom_px=bloom_px)
    assert np.median(errors) < 0.05


def test_kinds_draw_what_they_say(scene):
    cams, x, render = scene
    f, c = 40, 0
    q = np.rint(project(x[f], cams[c])).astype(int)
    grey = {kind: render(BASE.replace(marker_kind=kind, noise_sigma=0.0), c, f)[0] for kind in MARKER_KINDS}
    k = IDX["l_knee"]
    centre = {kind: float(img[q[k, 1], q[k, 0]]) for kind, img in grey.items()}
    assert centre["disc"] > 200 and centre["ring"] > 200 and centre["dark"] < 60 and centre["retro"] >= 250
    # a ring is dark around its bright centre; a disc is bright to its edge
    r = marker_radii_px(x[f], cams[c], marker_radius_m=BASE.marker_radius_m)[k]
    edge = (q[k, 1], int(round(q[k, 0] + 0.8 * r)))
    assert grey["ring"][edge] < 80 and grey["disc"][edge] > 180


def test_retro_dots_are_small_saturated_and_bloom(scene):
    cams, x, render = scene
    s = look_settings("retro", base=BASE).replace(noise_sigma=0.0)
    r = marker_radii_px(x[40], cams[0], marker_radius_m=s.marker_radius_m)
    assert np.all(r < 2.0)  # 0.0125 m at half the default scale: ~1.6 px
    retro, _ = render(s, 0, 40)
    disc, _ = render(s.replace(marker_kind="disc"), 0, 40)
    q = project(x[40], cams[0])
    k = IDX["l_knee"]
    xs, ys, _ = _window(retro, q[k], 8.0)
    ring = (np.hypot(xs - q[k, 0], ys - q[k, 1]) > r[k] + 1.5) & (np.hypot(xs - q[k, 0], ys - q[k, 1]) < r[k] + 4)
    iy, ix = ys[ring].astype(int), xs[ring].astype(int)
    assert retro[iy, ix].astype(float).mean() - disc[iy, ix].astype(float).mean() > 10  # the bloom
    assert retro.max() == 255


def test_mixed_markers_differ_per_landmark_and_keep_their_centres():
    styles = marker_styles(23, vary=True, seed=0)
    assert len({v.kind for v in styles}) >= 3
    factors = np.array([v.radius_factor for v in styles])
    contrast = np.array([v.contrast for v in styles])
    assert factors.max() / factors.min() > 2 and contrast.min() < 0.7 < contrast.max()
    assert marker_styles(23, vary=True, seed=0) == styles != marker_styles(23, vary=True, seed=1)
    # over a flat background, every style is centred on its landmark (exact coverage, point symmetry)
    cam = build_cameras(SynthSettings(k1=-20.0))[0]
    x = body_positions([0.3])[0]
    img, exposure = draw_body(np.full((768, 1024), 120.0), x, cam, marker_radius_m=0.03, segments=(), styles=styles)
    q = project(x, cam)
    r = marker_radii_px(x, cam, marker_radius_m=0.03) * factors
    errors = []
    for k in np.flatnonzero(exposure > 1 - 1e-9):
        bloom = 3.5 * (1.2 * r[k] + 0.8) if styles[k].kind == "retro" else 1.5
        if _isolated(q, r + np.where([v.kind == "retro" for v in styles], 3.5 * (1.2 * r + 0.8), 2.0), k):
            errors.append(np.hypot(*(_centroid(img - 120.0, q[k], r[k] + bloom) - q[k])))
    assert len(errors) >= 5 and max(errors) < 0.05
    # the truth records each landmark's kind and radius
    assert_allclose(exposure, marker_exposure(x, cam, marker_radius_m=0.03, segments=(), styles=styles))


def test_mixed_trial_truth_records_kinds_and_radii(tmp_path):
    s = look_settings("mixed", base=SynthSettings(image_size=(96, 64), fps=10.0, duration_s=0.1))
    trial = render_synthetic_trial(tmp_path, s)
    styles = marker_styles(23, vary=True, seed=s.seed)
    with np.load(tmp_path / "truth" / "truth.npz", allow_pickle=False) as z:
        assert z["marker_kind"].tolist() == [v.kind for v in styles]
        plain = marker_radii_px(z["positions_m"], trial.cameras[0], marker_radius_m=s.marker_radius_m)
        assert_allclose(z["marker_radius_px"][0], plain * [v.radius_factor for v in styles])


# --- markerless ----------------------------------------------------------------------------------------------
def _ring_score(img, c, r):
    """Normalised correlation of the image about ``c`` with a ring marker of radius ``r`` drawn there."""
    template = draw_marker(np.full(img.shape, 128.0), c, r)
    xs, ys, _ = _window(img, c, r + 1.5)
    inside = np.hypot(xs - c[0], ys - c[1]) <= r + 1.5
    a = img[ys[inside].astype(int), xs[inside].astype(int)].astype(float)
    b = template[ys[inside].astype(int), xs[inside].astype(int)].astype(float)
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum() / math.sqrt((a * a).sum() * (b * b).sum() + 1e-12))


def test_markerless_frames_show_no_markers_at_the_landmarks(scene):
    cams, x, render = scene
    scores = {}
    for look in ("ring", "markerless"):
        s = look_settings(look, base=BASE)
        values = []
        for c, cam in enumerate(cams):
            img, exposure = render(s, c, 40)
            q = project(x[40], cam)
            r = marker_radii_px(x[40], cam, marker_radius_m=s.marker_radius_m)
            values += [_ring_score(img, q[k], r[k]) for k in np.flatnonzero(exposure >= VISIBLE_EXPOSURE)]
        scores[look] = np.array(values)
    assert np.median(scores["ring"]) > 0.9
    assert np.max(scores["markerless"]) < 0.6 and np.median(scores["markerless"]) < 0.3


def test_markerless_truth_is_at_the_joint_centres(tmp_path):
    s = look_settings("markerless", base=SynthSettings(image_size=(96, 64), fps=10.0, duration_s=0.1))
    trial = render_synthetic_trial(tmp_path, s)
    with np.load(tmp_path / "truth" / "truth.npz", allow_pickle=False) as z:
        assert z["kind"].tolist() == ["feature"] * 23 and z["marker_kind"].tolist() == ["none"] * 23
        assert_allclose(z["positions_m"], body_positions(frame_times_s(s)), rtol=0, atol=0)
        assert_allclose(z["points2d_px"][1], project(z["positions_m"], trial.cameras[1]), rtol=0, atol=0)
        assert np.array_equal(z["visible"], z["exposure"] >= VISIBLE_EXPOSURE)


def test_markerless_visibility_is_the_landmarks_own_surface():
    # at the start the athlete faces -x: a camera there sees the front, one at +x the back
    x = body_positions(0.0)[0]
    front, back, side = (look_at_camera(n, position_m=p, target_m=(-0.7, 0.0, 1.0), image_size=(384, 288),
                                        focal_px=6400.0) for n, p in
                         (("F", (-50.7, 0.0, 1.5)), ("B", (49.3, 0.0, 1.5)), ("S", (-0.7, 50.0, 1.5))))
    seen = {cam.name: feature_exposure(x, cam, marker_radius_m=0.04) >= VISIBLE_EXPOSURE
            for cam in (front, back, side)}
    for name in ("navel", "suprasternale", "chin"):
        assert seen["F"][IDX[name]] and not seen["B"][IDX[name]], name
    assert seen["B"][IDX["cervicale"]] and not seen["F"][IDX["cervicale"]]
    for name in ("r_knee", "l_knee", "r_elbow", "l_elbow", "head_vertex"):
        assert seen["F"][IDX[name]] and seen["B"][IDX[name]], name
    # from the side (+y: the athlete's right) the far hip is behind the pelvis
    assert seen["S"][IDX["r_hip"]] and not seen["S"][IDX["l_hip"]]
    # over the turn, broadly where the markers would be visible
    s = SynthSettings()
    agree = []
    for cam in build_cameras(s):
        for xf in body_positions(frame_times_s(s)[::10]):
            agree.append((feature_exposure(xf, cam, marker_radius_m=0.04) >= 0.5)
                         == (marker_exposure(xf, cam, marker_radius_m=0.04) >= 0.5))
    assert np.mean(agree) > 0.85


def test_clothing_is_fixed_to_the_body():
    """Turning the athlete and the camera together about the circle leaves the image as it was."""
    x = body_positions(0.5)[0]
    bg = np.full((288, 384), 90.0)
    images = []
    for turn_deg in (0.0, 70.0):
        a = math.radians(turn_deg)
        R = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
        cam = look_at_camera("A", position_m=R @ np.array([35.0, -35.0, 1.5]), target_m=(0.0, 0.0, 1.0),
                             image_size=(384, 288), focal_px=6400.0)
        xr = x @ R.T
        albedo = clothing_albedo("kit", xr, cam, segments=SEGMENTS, seed=3)
        images.append(draw_body(bg, xr, cam, marker_radius_m=0.04, markers=[], albedo=albedo)[0])
    assert np.abs(images[0] - images[1]).max() < 0.5
    # and it is a texture: the shirt is not one grey
    torso = (images[0] != 90.0)
    assert np.std(images[0][torso]) > 30


# --- the camera ----------------------------------------------------------------------------------------------
def test_exposure_blur_widens_markers_along_their_motion(scene):
    cams, x, render = scene
    still = BASE.replace(marker_kind="disc")
    blur = still.replace(exposure_s=0.008)
    v = body_velocities(frame_times_s(BASE))
    checked = 0
    for c, cam in enumerate(cams):
        for f in (95, 100, 105, 110):
            L = project(x[f] + v[f] * 0.004, cam) - project(x[f] - v[f] * 0.004, cam)
            n = len(subframe_positions(x[f], cam, blur, time_s=f / BASE.fps))
            d0, e0 = _marker_only(render, still, c, f)
            d1, e1 = _marker_only(render, blur, c, f)
            q = project(x[f], cam)
            r = marker_radii_px(x[f], cam, marker_radius_m=0.04)
            length = np.hypot(*L.T)
            half = r + 2.5 + length / 2
            for k in np.flatnonzero((e0 > 0.999) & (e1 > 0.999) & (length > 5)):
                if not _isolated(q, half + 1.0, k):
                    continue
                u = L[k] / length[k]
                var = []
                for d in (d0, d1):
                    xs, ys, w = _window(d, q[k], half[k])
                    m = np.array([(w * xs).sum(), (w * ys).sum()]) / w.sum()
                    a = (xs - m[0]) * u[0] + (ys - m[1]) * u[1]
                    b = (ys - m[1]) * u[0] - (xs - m[0]) * u[1]
                    var.append(((w * a * a).sum() / w.sum(), (w * b * b).sum() / w.sum(), m))
                # a box of length L sampled at n points: variance L^2 (1 - 1/n^2) / 12 along the motion
                expected = length[k] ** 2 * (1 - 1 / n**2) / 12
                assert var[1][0] - var[0][0] == pytest.approx(expected, rel=0.1)
                assert abs(var[1][1] - var[0][1]) < 0.05 * expected
                # the streak is centred on the truth, up to the path's curvature (a e^2 / 24: e = 8 ms here)
                assert np.hypot(*(var[1][2] - q[k])) < 0.15
                checked += 1
    assert checked >= 2


def test_jpeg_changes_pixels_and_keeps_centres(scene):
    render = scene[2]
    s = BASE.replace(jpeg_quality=40, marker_kind="disc")
    a, _ = render(s, 0, 40)
    b, _ = render(s.replace(jpeg_quality=0), 0, 40)
    assert 0.5 < np.abs(a.astype(float) - b).mean() < 6
    assert np.median(_centre_errors(scene, s)) < 0.05


def test_video_files_per_camera(tmp_path):
    s = SynthSettings(image_size=(96, 64), fps=10.0, duration_s=0.2)
    png = render_synthetic_trial(tmp_path / "png", s)
    for codec, suffix in (("FFV1", ".avi"), ("MJPG", ".avi"), ("mp4v", ".mp4")):
        trial = render_synthetic_trial(tmp_path / codec, s.replace(codec=codec))
        assert trial.frame_dirs == (f"frames/A{suffix}", f"frames/B{suffix}")
        with pytest.raises(ValueError, match="video"):
            trial.frame_path(0, 0)
        for c in range(2):
            frames = open_frames(trial.out_dir / trial.frame_dirs[c])
            assert len(frames) == 3 and frames[0].shape == (64, 96)
            if codec == "FFV1":  # lossless: the very frames of the PNG trial
                for f in range(3):
                    ref = cv2.imread(str(png.frame_path(c, f)), cv2.IMREAD_UNCHANGED) / 255.0
                    assert_allclose(frames[f], ref, atol=1e-6)
        assert not [p for p in (trial.out_dir / "frames").iterdir() if p.name.startswith(".")]


def test_grain_is_multiplicative_and_spatially_correlated(scene):
    render = scene[2]
    s = BASE.replace(noise_sigma=0.0, blur_sigma_px=0.0)
    plain, _ = render(s, 0, 40)
    grainy, _ = render(s.replace(grain=0.08), 0, 40)
    ok = (plain > 40) & (plain < 215)
    rel = np.where(ok, grainy.astype(float) / np.maximum(plain, 1) - 1.0, np.nan)
    assert np.nanstd(rel) == pytest.approx(0.08, rel=0.25)
    a, b = rel[:, :-1], rel[:, 1:]
    both = np.isfinite(a) & np.isfinite(b)
    assert np.corrcoef(a[both], b[both])[0, 1] > 0.5  # neighbours share grains (white noise: ~0)


def test_low_contrast_scales_about_mid_grey(scene):
    render = scene[2]
    s = BASE.replace(noise_sigma=0.0)
    full, _ = render(s, 1, 40)
    flat, _ = render(s.replace(contrast=0.4), 1, 40)
    assert np.abs(flat - (MID_GREY + 0.4 * (full.astype(float) - MID_GREY))).max() <= 1.0
    assert flat.std() < 0.45 * full.std()


# --- the venue and its light ---------------------------------------------------------------------------------
def _blob_count(img, r):
    """Places above the horizon that look like a ring marker of radius ``r`` (correlation > 0.7)."""
    template = draw_marker(np.full((2 * int(r) + 7,) * 2, 128.0), (int(r) + 3,) * 2, r).astype(np.float32)
    score = cv2.matchTemplate(img.astype(np.float32), template, cv2.TM_CCOEFF_NORMED)
    peaks = (score > 0.7) & (score == cv2.dilate(score, np.ones((9, 9))))
    return int(peaks[: img.shape[0] // 2].sum())


def test_crowd_is_busy_with_marker_like_blobs_and_dark_is_dark():
    s = SynthSettings(image_size=(512, 384))
    cam = build_cameras(s)[0]
    today = render_background(cam, s)
    crowd = render_background(cam, s.replace(background="crowd"))
    dark = render_background(cam, s.replace(background="dark"))
    assert _blob_count(crowd, 5.0) >= 5 and _blob_count(today, 5.0) == 0
    top = slice(0, 150)
    assert crowd[top].std() > 2 * today[top].std()
    assert dark.mean() < 0.5 * today.mean()
    assert np.array_equal(today[-20:], crowd[-20:])  # the ground near the camera is the same


def test_uneven_lighting_and_flicker():
    s = BASE.replace(lighting=0.6, flicker=0.04)
    a, b = illumination(s, 0), illumination(s, 1)
    assert a.shape == (288, 384) and not np.allclose(a, b)
    assert 0.7 - 1e-6 <= a.min() and a.max() <= 1.3 + 1e-6 and a.max() - a.min() > 0.3
    gains = [illumination(s, 0, frame_index=f) / a for f in range(20)]
    spread = np.std([g.mean() for g in gains])
    assert 0.02 < spread < 0.06
    # the frames carry the map
    cam = build_cameras(s)[0]
    bg = render_background(cam, s)
    x = body_positions(frame_times_s(s))
    plain = s.replace(lighting=0.0, flicker=0.0, noise_sigma=0.0, blur_sigma_px=0.0)
    lit, _ = render_frame(x[5], cam, s.replace(noise_sigma=0.0, blur_sigma_px=0.0), background=bg, frame_index=5,
                          camera_index=0)
    ref, _ = render_frame(x[5], cam, plain, background=bg, frame_index=5, camera_index=0)
    ok = ref > 80  # 8-bit rounding: below 1.3 % in the ratio
    assert_allclose(lit[ok] / ref[ok].astype(float), illumination(s, 0, frame_index=5)[ok], rtol=0.03)


# --- the framing ---------------------------------------------------------------------------------------------
def test_small_athlete_and_heavier_occlusion():
    s = SynthSettings()
    x = body_positions(frame_times_s(s)[::8])
    small = look_settings("small")
    r0 = marker_radii_px(x, build_cameras(s)[0], marker_radius_m=0.04)
    r1 = marker_radii_px(x, build_cameras(small)[0], marker_radius_m=0.04)
    assert_allclose(r1 / r0, 0.4)
    occlusion = look_settings("occlusion")

    def visible(settings):
        segs = body_segments(settings.limb_girth)
        return np.mean([marker_exposure(xf, cam, marker_radius_m=0.04, segments=segs) >= VISIBLE_EXPOSURE
                        for cam in build_cameras(settings) for xf in x])
    assert visible(occlusion) < visible(s) - 0.05


@pytest.mark.parametrize("call, match", [
    (lambda: illumination(SynthSettings(), -1), "camera_index"),
    (lambda: illumination(SynthSettings(), 0, frame_index=1.5), "frame_index"),
    (lambda: illumination(SynthSettings(), True), "camera_index"),
    (lambda: marker_styles(-2), "n"),
    (lambda: marker_styles(3, seed=-1), "seed"),
    (lambda: subframe_positions(np.zeros((2, 5, 3)), build_cameras(SynthSettings())[0], SynthSettings(),
                                time_s=0.0), "positions_m"),
])
def test_look_helpers_reject_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
