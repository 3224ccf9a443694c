"""The review's click store and edit log, flagged samples, and epipolar curves (truth by construction)."""

import json
import os
import threading

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status, distance_to_curve, epipolar_curve, look_at_camera, project
from kinodigit import TrialError, TrialSpec, read_seeds
from kinodigit.review import EDITS_FILE, Click, ReviewStore, flagged_samples
from kinodigit.trial import CameraSource

SPEC = TrialSpec(name="t", fps=100.0, landmarks=("a", "b", "c"),
                 cameras=(CameraSource("A", "frames/A"), CameraSource("B", "frames/B")))


def _store(folder, **kw):
    return ReviewStore(folder, SPEC, n_frames=10, image_sizes=[(64, 48), (64, 48)], **kw)


def test_first_click_is_a_seed_later_ones_corrections_and_both_are_saved_at_once(tmp_path):
    st = _store(tmp_path)
    e1 = st.click(camera=0, frame=2, landmark=1, x_px=10.25, y_px=20.5)
    e2 = st.click(camera=0, frame=5, landmark=1, x_px=12.0, y_px=21.0)
    e3 = st.click(camera=1, frame=5, landmark=1, x_px=3.0, y_px=4.0)  # another camera: its first click
    assert (e1.after.status, e2.after.status, e3.after.status) == ("seeded", "corrected", "seeded")
    seeds = {(s.camera, s.frame, s.landmark): s for s in read_seeds(tmp_path, SPEC)}  # on disk already
    assert (seeds[(0, 2, 1)].x_px, seeds[(0, 2, 1)].y_px) == (10.25, 20.5)
    assert seeds[(0, 5, 1)].status == int(Status.CORRECTED)
    assert seeds[(0, 2, 1)].status == int(Status.SEEDED)
    doc = json.loads((tmp_path / EDITS_FILE).read_text())
    assert doc["format_version"] == 1 and doc["units"] == "px"
    assert [(e["camera"], e["frame"], e["landmark"]) for e in doc["edits"]] == [("A", 2, "b"), ("A", 5, "b"),
                                                                               ("B", 5, "b")]


def test_moving_a_click_keeps_its_status_and_logs_the_previous_value_and_undo_restores_it(tmp_path):
    st = _store(tmp_path)
    st.click(camera=0, frame=2, landmark=0, x_px=10.0, y_px=20.0)
    e = st.click(camera=0, frame=2, landmark=0, x_px=11.0, y_px=19.0)
    assert e.before == Click(10.0, 20.0, "seeded") and e.after == Click(11.0, 19.0, "seeded")
    assert st.undo() == e
    assert st.clicks()[(0, 2, 0)] == Click(10.0, 20.0, "seeded")
    assert read_seeds(tmp_path, SPEC)[0].x_px == 10.0
    st.undo()
    assert st.clicks() == {} and st.undo() is None
    assert "x_px" in (tmp_path / "seeds.csv").read_text()  # a header, no rows


def test_delete_and_its_undo(tmp_path):
    st = _store(tmp_path)
    st.click(camera=1, frame=0, landmark=2, x_px=1.0, y_px=2.0)
    e = st.delete(camera=1, frame=0, landmark=2)
    assert e.kind == "delete" and e.after is None and st.clicks() == {}
    with pytest.raises(KeyError, match="no click of landmark 'c' at frame 0 in camera 'B'"):
        st.delete(camera=1, frame=0, landmark=2)
    st.undo()
    assert st.clicks() == {(1, 0, 2): Click(1.0, 2.0, "seeded")}


def test_a_restarted_store_shows_the_same_state_and_can_still_undo(tmp_path):
    st = _store(tmp_path)
    st.click(camera=0, frame=1, landmark=0, x_px=5.0, y_px=6.0)
    st.click(camera=0, frame=1, landmark=0, x_px=7.0, y_px=8.0)
    again = _store(tmp_path)
    assert again.clicks() == st.clicks() and again.edits() == st.edits()
    again.undo()
    assert again.clicks()[(0, 1, 0)] == Click(5.0, 6.0, "seeded")


def test_a_log_entry_whose_seeds_write_never_happened_is_dropped(tmp_path):
    """A server killed between writing the log and seeds.csv: the click was never reported saved."""
    st = _store(tmp_path)
    st.click(camera=0, frame=1, landmark=0, x_px=5.0, y_px=6.0)
    saved = (tmp_path / "seeds.csv").read_bytes()
    st.click(camera=0, frame=3, landmark=0, x_px=9.0, y_px=9.0)
    (tmp_path / "seeds.csv").write_bytes(saved)  # as if the kill came before the seeds.csv rename
    again = _store(tmp_path)
    assert again.clicks() == {(0, 1, 0): Click(5.0, 6.0, "seeded")}
    assert [e.frame for e in again.edits()] == [1]
    assert again.click(camera=0, frame=4, landmark=0, x_px=1.0, y_px=1.0).n == 3  # numbers are never reused


def test_seeds_changed_by_another_program_win_and_block_undo_of_that_click(tmp_path):
    st = _store(tmp_path)
    st.click(camera=0, frame=1, landmark=0, x_px=5.0, y_px=6.0)
    text = (tmp_path / "seeds.csv").read_text().replace("5.0,6.0", "5.5,6.5")
    (tmp_path / "seeds.csv").write_text(text)
    os.utime(tmp_path / "seeds.csv", ns=(1, 1))  # a different modification time, whatever the clock
    assert st.clicks()[(0, 1, 0)].x_px == 5.5
    with pytest.raises(RuntimeError, match="changed outside the review page"):
        st.undo()


def test_concurrent_clicks_from_many_threads_are_all_saved(tmp_path):
    st = _store(tmp_path)
    def work(k):
        for f in range(10):
            st.click(camera=k % 2, frame=f, landmark=k % 3, x_px=float(f) + 0.25 * k, y_px=1.0)
    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    on_disk = {(s.camera, s.frame, s.landmark) for s in read_seeds(tmp_path, SPEC)}
    assert on_disk == set(st.clicks()) and len(on_disk) == 60
    assert len(st.edits()) == 60


@pytest.mark.parametrize("kw, match", [
    ({"camera": 2}, r"camera: expected an index 0\.\.1, got 2"),
    ({"frame": 10}, r"frame: expected an index 0\.\.9, got 10"),
    ({"frame": -1}, r"frame: expected an index 0\.\.9, got -1"),
    ({"landmark": "a"}, r"landmark: expected an index 0\.\.2, got 'a'"),
    ({"x_px": 63.6}, r"x_px: expected a number in -0\.5\.\.63\.5 \(inside the 64x48 px image of camera 'A'\)"),
    ({"y_px": float("nan")}, r"y_px: expected a number in -0\.5\.\.47\.5"),
    ({"x_px": True}, r"x_px: expected a number"),
    ({"y_px": "3"}, r"y_px: expected a number"),
])
def test_bad_clicks_are_refused_and_nothing_is_written(tmp_path, kw, match):
    st = _store(tmp_path)
    args = {"camera": 0, "frame": 0, "landmark": 0, "x_px": 1.0, "y_px": 1.0, **kw}
    with pytest.raises(ValueError, match=match):
        st.click(**args)
    assert not (tmp_path / "seeds.csv").exists() and not (tmp_path / EDITS_FILE).exists()


@pytest.mark.parametrize("doc, match", [
    ("{", "not a readable JSON file"),
    ('{"format_version": 2, "edits": []}', "format_version: expected 1, got 2"),
    ('{"edits": []}', "format_version: expected 1, got None"),
    ('{"format_version": 1, "edits": [{"n": 1}]}', r"edits\[0\]: expected n, kind"),
    ('{"format_version": 1, "edits": [{"n": 1, "kind": "click", "camera": "Z", "frame": 0, "landmark": "a",'
     ' "before": null, "after": null}]}', r"edits\[0\]: expected n, kind, a camera and landmark of trial.toml"),
    ('{"format_version": 1, "edits": [{"n": 1, "kind": "click", "camera": "A", "frame": 0, "landmark": "a",'
     ' "before": {"x_px": 1, "y_px": 1, "status": "tracked"}, "after": null}]}', r"status: expected one of"),
])
def test_a_bad_edit_log_is_named(tmp_path, doc, match):
    (tmp_path / EDITS_FILE).write_text(doc)
    with pytest.raises(TrialError, match=match):
        _store(tmp_path)


def test_flagged_samples_are_runs_in_frame_order():
    T, K = 8, 2
    st = np.full((2, T, K), int(Status.TRACKED), np.int8)
    sg = np.full((2, T, K), 0.1)
    st[0, 3:6, 1] = int(Status.LOST)
    st[1, 2, 0] = int(Status.PREDICTED)
    sg[1, 6, 1] = 0.9
    st[1, :, 1][[0, 1, 2, 3, 4, 5, 7]] = int(Status.MISSING)  # camera B tracks landmark 1 only at frame 6
    gap = np.full((T, K), 0.001)
    gap[4, 0] = 0.05
    out = flagged_samples(st, sg, ray_gap_m=gap, segment_frames={1: [7]})
    assert [(f["frame"], f["camera"], f["landmark"], f["frames"], f["why"]) for f in out] == [
        (2, 1, 0, 1, "flagged"), (3, 0, 1, 3, "lost"), (4, None, 0, 1, "ray gap"), (6, 1, 1, 1, "uncertain"),
        (7, None, 1, 1, "segment length")]


def test_flagged_samples_skip_landmarks_never_tracked_in_a_camera():
    st = np.full((1, 4, 1), int(Status.LOST), np.int8)
    assert flagged_samples(st, np.full((1, 4, 1), np.nan)) == []


@pytest.mark.parametrize("args, match", [
    ((np.zeros((2, 3)), np.zeros((2, 3))), r"expected two \(C, T, K\) arrays"),
    ((np.zeros((1, 3, 2)), np.zeros((1, 3, 1))), r"expected two \(C, T, K\) arrays of one shape"),
])
def test_flagged_samples_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        flagged_samples(*args)


def test_epipolar_curve_passes_through_the_other_views_of_points_on_the_ray():
    """Known 3-D points through known cameras (with distortion): each lies on the other's epipolar curve."""
    a = look_at_camera("A", position_m=(12, -3, 1.5), target_m=(0, 0, 1), focal_px=900, image_size=(800, 600),
                       dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    b = look_at_camera("B", position_m=(-2, 11, 1.2), target_m=(0, 0, 1), focal_px=900, image_size=(800, 600),
                       dist=(-0.15, 0.0, 0.0, 0.0, 0.0))
    rng = np.random.default_rng(3)
    pts = rng.uniform([-1.5, -1.5, 0.0], [1.5, 1.5, 2.0], (20, 3))
    pa, pb = project(pts, a), project(pts, b)
    for p, q in zip(pa, pb):
        curve = epipolar_curve(p, a, b, n_points=2000)
        # distance to the drawn polyline: its chords stray < 0.05 px from the true curve at this density
        assert distance_to_curve(q, curve) < 0.05
        assert np.all(np.hypot(*np.diff(curve, axis=0).T) < 40)  # no jump: the far field does not fold back


@pytest.mark.parametrize("kw, match", [
    ({"point_px": (np.nan, 1.0)}, "point_px: expected a finite"),
    ({"near_m": 0.0}, "near_m, far_m: expected 0 < near_m < far_m"),
    ({"far_m": 0.1}, "near_m, far_m: expected 0 < near_m < far_m"),
    ({"n_points": 1}, r"n_points: expected an integer >= 2"),
    ({"margin_px": -1.0}, r"margin_px: expected a number >= 0"),
])
def test_epipolar_curve_bad_input(kw, match):
    a = look_at_camera("A", position_m=(10, 0, 1), target_m=(0, 0, 1), focal_px=800, image_size=(640, 480))
    args = {"point_px": (320.0, 240.0), "camera_from": a, "camera_to": a, **kw}
    with pytest.raises(ValueError, match=match):
        epipolar_curve(args.pop("point_px"), args.pop("camera_from"), args.pop("camera_to"), **args)


def test_epipolar_curve_of_a_camera_behind_is_empty():
    a = look_at_camera("A", position_m=(10, 0, 1), target_m=(0, 0, 1), focal_px=800, image_size=(640, 480))
    b = look_at_camera("B", position_m=(20, 0, 1), target_m=(30, 0, 1), focal_px=800, image_size=(640, 480))
    assert_allclose(epipolar_curve((320.0, 240.0), a, b).shape, (0, 2))  # exact: no sample in front of B


def test_3d_flags_are_read_from_the_last_run(tmp_path):
    from kinodigit.review import read_3d_flags

    (tmp_path / "out").mkdir()
    assert read_3d_flags(tmp_path, ("r_elbow", "r_wrist"), 3) == (None, {})  # no run yet
    rows = ["frame,landmark,ray_gap_m", "0,r_elbow,0.001", "1,r_elbow,0.05", "2,r_wrist,"]
    (tmp_path / "out" / "points3d.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "out" / "summary.json").write_text(json.dumps(
        {"segment_lengths": {"r_forearm": {"median_m": 0.3, "flagged_frames": [2]}}}))
    gap, seg = read_3d_flags(tmp_path, ("r_elbow", "r_wrist"), 3)
    assert_allclose(gap, [[0.001, np.nan], [0.05, np.nan], [np.nan, np.nan]])  # exact: the file's values
    assert seg == {0: [2], 1: [2]}  # both ends of the forearm (a summary that does not name them: the model's names)
    rows = ["frame,landmark,ray_gap_m", "0,ELB,0.001", "1,ELB,0.05", "2,WRI,"]
    (tmp_path / "out" / "points3d.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "out" / "summary.json").write_text(json.dumps(
        {"segment_lengths": {"r_forearm": {"landmarks": ["WRI", "ELB"], "median_m": 0.3, "flagged_frames": [1]}}}))
    assert read_3d_flags(tmp_path, ("ELB", "WRI"), 3)[1] == {0: [1], 1: [1]}  # the trial's own names
    (tmp_path / "out" / "points3d.csv").write_text("frame,landmark,ray_gap_m\n0,nose,0.1\n")
    with pytest.raises(TrialError, match=r"points3d.csv: line 2: expected frame, landmark and ray_gap_m"):
        read_3d_flags(tmp_path, ("r_elbow", "r_wrist"), 3)


@pytest.mark.parametrize("args, match", [
    (((np.inf, 0.0), np.zeros((2, 2))), "point_px: expected a finite"),
    (((0.0, 0.0), np.zeros((2, 3))), r"curve_px: expected shape \(N, 2\)"),
])
def test_distance_to_curve_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        distance_to_curve(*args)


def test_distance_to_curve_of_a_point_and_of_nothing():
    assert distance_to_curve((3.0, 4.0), np.zeros((1, 2))) == 5.0  # exact: a 3-4-5 triangle
    assert distance_to_curve((3.0, 4.0), np.zeros((0, 2))) == np.inf


# -- versioned writes: an edit says what it saw -------------------------------------------------------
def test_an_edit_on_a_stale_view_is_refused_and_nothing_is_written(tmp_path):
    from kinodigit.review import StaleEdit

    st = _store(tmp_path)
    st.click(camera=0, frame=1, landmark=0, x_px=5.0, y_px=6.0, before=None)  # tab 1: saw no click
    files = {n: (tmp_path / n).read_bytes() for n in ("seeds.csv", EDITS_FILE)}
    with pytest.raises(StaleEdit, match=r"'a' at frame 1 in camera 'A' was changed in another tab or program "
                                        r"\(now \(5\.00, 6\.00\) px, seeded\)"):
        st.click(camera=0, frame=1, landmark=0, x_px=7.0, y_px=8.0, before=None)  # tab 2: saw no click either
    with pytest.raises(StaleEdit, match="changed in another tab"):
        st.delete(camera=0, frame=1, landmark=0, before=Click(5.0, 6.5, "seeded"))
    assert {n: (tmp_path / n).read_bytes() for n in files} == files
    e = st.click(camera=0, frame=1, landmark=0, x_px=7.0, y_px=8.0, before=Click(5.0, 6.0, "seeded"))
    assert e.before == Click(5.0, 6.0, "seeded") and e.after == Click(7.0, 8.0, "seeded")


def test_undo_names_the_edit_it_undoes(tmp_path):
    from kinodigit.review import StaleEdit

    st = _store(tmp_path)
    e1 = st.click(camera=0, frame=1, landmark=0, x_px=5.0, y_px=6.0)
    e2 = st.click(camera=1, frame=1, landmark=0, x_px=1.0, y_px=2.0)  # another tab's
    with pytest.raises(StaleEdit, match=f"the last edit is edit {e2.n}, made in another tab, not edit {e1.n}"):
        st.undo(n=e1.n)
    assert st.undo(n=e2.n) == e2 and st.undo(n=e1.n) == e1 and st.clicks() == {}
    with pytest.raises(ValueError, match="n: expected an edit number"):
        st.undo(n="1")


# -- estimated clicks: a person's estimate of a landmark hidden there ----------------------------------------
def _on_disk(folder):
    return {(s.camera, s.frame, s.landmark): s.status for s in read_seeds(folder, SPEC)}


def test_a_click_marked_estimated_is_saved_as_estimated_and_undo_restores_its_status(tmp_path):
    st = _store(tmp_path)
    st.click(camera=0, frame=2, landmark=1, x_px=10.25, y_px=20.5)
    e = st.set_estimated(camera=0, frame=2, landmark=1, estimated=True, before=Click(10.25, 20.5, "seeded"))
    assert (e.kind, e.before, e.after) == ("status", Click(10.25, 20.5, "seeded"), Click(10.25, 20.5, "estimated"))
    assert _on_disk(tmp_path) == {(0, 2, 1): int(Status.ESTIMATED)}
    assert "estimated" in (tmp_path / "seeds.csv").read_text()
    assert json.loads((tmp_path / EDITS_FILE).read_text())["edits"][-1]["kind"] == "status"
    moved = st.click(camera=0, frame=2, landmark=1, x_px=11.0, y_px=21.0)  # moving an estimate keeps it one
    assert moved.after == Click(11.0, 21.0, "estimated")
    assert st.undo() == moved and st.undo() == e
    assert st.clicks() == {(0, 2, 1): Click(10.25, 20.5, "seeded")}
    assert _on_disk(tmp_path) == {(0, 2, 1): int(Status.SEEDED)}


def test_only_key_frames_decide_seeded_or_corrected(tmp_path):
    """Estimates are not key frames: a click beside only estimates is the seed; one no longer estimated is
    the seed if it is the landmark's only key frame in that camera, else a correction."""
    st = _store(tmp_path)
    st.click(camera=0, frame=2, landmark=0, x_px=5.0, y_px=5.0)
    st.set_estimated(camera=0, frame=2, landmark=0, estimated=True)
    assert st.click(camera=0, frame=5, landmark=0, x_px=6.0, y_px=6.0).after.status == "seeded"
    assert st.click(camera=0, frame=7, landmark=0, x_px=7.0, y_px=7.0).after.status == "corrected"
    assert st.click(camera=1, frame=2, landmark=0, x_px=7.0, y_px=7.0).after.status == "seeded"  # camera B
    assert st.set_estimated(camera=0, frame=2, landmark=0, estimated=False).after.status == "corrected"
    for f in (5, 7):
        st.set_estimated(camera=0, frame=f, landmark=0, estimated=True)
    st.set_estimated(camera=0, frame=2, landmark=0, estimated=True)
    assert st.set_estimated(camera=0, frame=2, landmark=0, estimated=False).after.status == "seeded"
    assert _on_disk(tmp_path) == {(0, 2, 0): int(Status.SEEDED), (0, 5, 0): int(Status.ESTIMATED),
                                  (0, 7, 0): int(Status.ESTIMATED), (1, 2, 0): int(Status.SEEDED)}


def test_estimated_clicks_and_their_edits_survive_a_restart(tmp_path):
    st = _store(tmp_path)
    st.click(camera=1, frame=3, landmark=2, x_px=1.5, y_px=2.5)
    st.set_estimated(camera=1, frame=3, landmark=2, estimated=True)
    again = _store(tmp_path)
    assert again.clicks() == {(1, 3, 2): Click(1.5, 2.5, "estimated")} and again.edits() == st.edits()
    assert again.undo().kind == "status"
    assert _store(tmp_path).clicks() == {(1, 3, 2): Click(1.5, 2.5, "seeded")}


def test_an_edit_log_written_before_estimates_still_loads(tmp_path):
    (tmp_path / "seeds.csv").write_text("camera,frame,landmark,x_px,y_px\nA,1,a,5.0,6.0\n")
    (tmp_path / EDITS_FILE).write_text(json.dumps(
        {"format_version": 1, "units": "px", "pixel_origin": "center of top-left pixel", "next_n": 2,
         "edits": [{"n": 1, "kind": "click", "camera": "A", "frame": 1, "landmark": "a", "before": None,
                    "after": {"x_px": 5.0, "y_px": 6.0, "status": "seeded"}}]}))
    st = _store(tmp_path)
    assert [e.n for e in st.edits()] == [1]
    assert st.set_estimated(camera=0, frame=1, landmark=0, estimated=True).n == 2


def test_marking_an_estimate_estimated_again_is_refused(tmp_path):
    st = _store(tmp_path)
    st.click(camera=0, frame=1, landmark=0, x_px=5.0, y_px=6.0)
    st.set_estimated(camera=0, frame=1, landmark=0, estimated=True)
    with pytest.raises(ValueError, match=r"estimated: the click of 'a' at frame 1 in camera 'A' is already estimated"):
        st.set_estimated(camera=0, frame=1, landmark=0, estimated=True)
    assert len(st.edits()) == 2


def test_marking_a_stale_view_estimated_is_refused_and_nothing_is_written(tmp_path):
    from kinodigit.review import StaleEdit

    st = _store(tmp_path)
    st.click(camera=0, frame=1, landmark=0, x_px=5.0, y_px=6.0)
    st.click(camera=0, frame=1, landmark=0, x_px=7.0, y_px=8.0)  # another tab moved it
    files = {n: (tmp_path / n).read_bytes() for n in ("seeds.csv", EDITS_FILE)}
    with pytest.raises(StaleEdit, match=r"was changed in another tab or program \(now \(7\.00, 8\.00\) px, seeded\)"):
        st.set_estimated(camera=0, frame=1, landmark=0, estimated=True, before=Click(5.0, 6.0, "seeded"))
    with pytest.raises(StaleEdit, match="changed in another tab"):
        st.set_estimated(camera=0, frame=1, landmark=0, estimated=True, before=None)
    assert {n: (tmp_path / n).read_bytes() for n in files} == files


@pytest.mark.parametrize("kw, error, match", [
    ({"camera": 2}, ValueError, r"camera: expected an index 0\.\.1, got 2"),
    ({"frame": 10}, ValueError, r"frame: expected an index 0\.\.9, got 10"),
    ({"landmark": "a"}, ValueError, r"landmark: expected an index 0\.\.2, got 'a'"),
    ({"estimated": "yes"}, ValueError, r"estimated: expected true or false, got 'yes'"),
    ({"estimated": 1}, ValueError, r"estimated: expected true or false, got 1"),
    ({"estimated": None}, ValueError, r"estimated: expected true or false, got None"),
    ({"estimated": False}, ValueError, r"estimated: the click of 'a' at frame 1 in camera 'A' is not estimated "
                                       r"\(it is seeded\)"),
    ({"frame": 2}, KeyError, r"no click of landmark 'a' at frame 2 in camera 'A' to mark as estimated"),
])
def test_bad_estimated_edits_are_refused_and_nothing_is_written(tmp_path, kw, error, match):
    st = _store(tmp_path)
    st.click(camera=0, frame=1, landmark=0, x_px=5.0, y_px=6.0)
    files = {n: (tmp_path / n).read_bytes() for n in ("seeds.csv", EDITS_FILE)}
    with pytest.raises(error, match=match):
        st.set_estimated(**{"camera": 0, "frame": 1, "landmark": 0, "estimated": True, **kw})
    assert {n: (tmp_path / n).read_bytes() for n in files} == files and len(st.edits()) == 1


def test_an_estimate_is_not_a_flag_but_the_run_that_disagrees_with_it_is():
    """A tracked run 12 px from a person's estimate (sigma 3 px) is cut; the estimate itself is not listed."""
    from vision import apply_estimates

    T = 8
    xy = np.zeros((T, 1, 2))
    xy[:, 0, 0] = np.arange(T, dtype=float)
    st = np.array([[int(Status.SEEDED)]] + [[int(Status.TRACKED)]] * (T - 1), np.int8)
    est = apply_estimates(xy, np.full((T, 1), 0.1), np.ones((T, 1)), st, {0: [(4, 16.0, 0.0)]},
                          estimated_sigma_px=3.0)
    assert est.status[4, 0] == int(Status.ESTIMATED) and est.sigma_px[4, 0] == 3.0  # > max_sigma_px 0.5
    out = flagged_samples(est.status[None], est.sigma_px[None])
    assert [(f["frame"], f["frames"], f["why"]) for f in out] == [(1, 3, "flagged"), (5, 3, "flagged")]
    only = np.full((1, T, 1), int(Status.TRACKED), np.int8)
    only[0, 4, 0] = int(Status.ESTIMATED)  # an estimate that agrees: nothing to look at
    assert flagged_samples(only, np.where(only == int(Status.ESTIMATED), 3.0, 0.1)) == []
