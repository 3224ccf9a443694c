"""Tests of vision.frames and vision.video: numbered image folders, videos, grey float conversion."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from vision import video as video_mod
from vision.frames import (
    ArrayFrames,
    FrameError,
    FrameSource,
    ImageFolderFrames,
    list_frame_files,
    open_frames,
    to_grey_float32,
)
from vision.video import VideoFrames


def _touch(folder, *names):
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / n).write_bytes(b"")
    return folder


def _grey_frames(n, shape=(24, 32), seed=0):
    """n distinct 8-bit grey frames (uint8)."""
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, size=shape, dtype=np.uint8) for _ in range(n)]


def _write_folder(folder, images, pattern="frame_{:03d}.png"):
    folder.mkdir(parents=True, exist_ok=True)
    for i, img in enumerate(images):
        assert cv2.imwrite(str(folder / pattern.format(i + 1)), img)
    return folder


def _write_video(path, images, fourcc):
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25.0, (w, h), True)
    assert writer.isOpened()
    for img in images:
        writer.write(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img)
    writer.release()
    return path


# --- list_frame_files -----------------------------------------------------------------------


def test_numeric_not_lexical_order(tmp_path):
    names = ["f10.png", "f2.png", "f1.png", "f100.png", "f9.png", "f11.png"]
    _touch(tmp_path, *names)
    assert [p.name for p in list_frame_files(tmp_path)] == ["f1.png", "f2.png", "f9.png", "f10.png", "f11.png", "f100.png"]


def test_last_number_counts_and_leading_zeros(tmp_path):
    # the camera number (cam2) is not the frame number; zero padding does not matter
    _touch(tmp_path, "cam2_0010.tif", "cam2_0009.TIF", "cam2_11.jpg")
    assert [p.name for p in list_frame_files(tmp_path)] == ["cam2_0009.TIF", "cam2_0010.tif", "cam2_11.jpg"]


def test_hidden_files_and_subfolders_ignored(tmp_path):
    _touch(tmp_path, "a1.png", "a2.png", ".DS_Store", "._a1.png", "Thumbs.db")
    (tmp_path / "thumbnails").mkdir()
    assert [p.name for p in list_frame_files(tmp_path)] == ["a1.png", "a2.png"]


def test_gap_in_numbers_is_logged(tmp_path, caplog):
    _touch(tmp_path, "f1.png", "f2.png", "f5.png")
    with caplog.at_level("WARNING", logger="vision.frames"):
        assert len(list_frame_files(tmp_path)) == 3
    assert "f2.png is followed by f5.png" in caplog.text


@pytest.mark.parametrize(
    "names, match",
    [
        (None, r"missing: folder not found"),
        ([], r"empty: no image files"),
        ([".hidden.png"], r"empty: no image files"),
        (["f1.png", "notes.txt"], r"notes\.txt: not an image file"),
        (["f1.png", "frame.png"], r"frame\.png: no frame number"),
        (["f1.png", "f01.png"], r"frame number 1 is also used by"),
    ],
    ids=["missing", "empty", "only-hidden", "non-image", "no-number", "duplicate-number"],
)
def test_list_frame_files_errors(tmp_path, names, match):
    folder = tmp_path / ("missing" if names is None else "empty")
    if names is not None:
        _touch(folder, *names)
    with pytest.raises(FrameError, match=match):
        list_frame_files(folder)


def test_list_frame_files_names_the_camera_and_rejects_a_file(tmp_path):
    f = tmp_path / "clip.txt"
    f.write_text("x")
    with pytest.raises(FrameError, match=r"^camera B: .*clip\.txt: is not a folder"):
        list_frame_files(f, camera="B")


# --- reading images -------------------------------------------------------------------------


def test_8bit_grey_folder_values_and_order(tmp_path):
    imgs = _grey_frames(3)
    src = open_frames(_write_folder(tmp_path / "A", imgs))
    assert isinstance(src, ImageFolderFrames) and isinstance(src, FrameSource)
    assert len(src) == 3 and src.image_size == (32, 24) and src.path == tmp_path / "A"
    for i in range(3):
        frame = src[i]
        assert frame.dtype == np.float32 and frame.shape == (24, 32)
        # exact to float32 rounding of k / 255
        assert_allclose(frame, imgs[i] / 255.0, rtol=0, atol=1e-7)
    assert_array_equal(src[-1], src[2])


def test_16bit_grey_is_scaled_by_65535(tmp_path):
    img = np.array([[0, 1, 32768, 65535]], dtype=np.uint16).repeat(3, axis=0)
    assert cv2.imwrite(str(tmp_path / "f1.png"), img)
    frame = open_frames(tmp_path)[0]
    # float32 keeps ~7 significant digits: 1/65535 is resolved
    assert_allclose(frame, img / 65535.0, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("dtype, full", [(np.uint8, 255), (np.uint16, 65535)])
def test_colour_is_converted_to_grey(tmp_path, dtype, full):
    bgr = np.zeros((4, 6, 3), dtype=dtype)
    bgr[0, :, 0] = full  # blue
    bgr[1, :, 1] = full  # green
    bgr[2, :, 2] = full  # red
    bgr[3] = full  # white
    assert cv2.imwrite(str(tmp_path / "f1.png"), bgr)
    frame = open_frames(tmp_path)[0]
    # OpenCV's BGR2GRAY weights (0.114, 0.587, 0.299); float32 conversion, no rounding to integers
    assert_allclose(frame[:, 0], [0.114, 0.587, 0.299, 1.0], atol=1e-6)


def test_bgra_png_is_converted_to_grey(tmp_path):
    bgra = np.zeros((2, 2, 4), dtype=np.uint8)
    bgra[..., 1] = 255
    bgra[..., 3] = 128  # alpha is ignored
    assert cv2.imwrite(str(tmp_path / "f1.png"), bgra)
    assert_allclose(open_frames(tmp_path)[0], 0.587, atol=1e-6)


@pytest.mark.parametrize("suffix", [".jpg", ".tif", ".bmp"])
def test_other_formats(tmp_path, suffix):
    img = np.full((8, 8), 200, dtype=np.uint8)
    assert cv2.imwrite(str(tmp_path / f"f1{suffix}"), img)
    # flat grey survives JPEG within one level
    assert_allclose(open_frames(tmp_path)[0], 200 / 255, atol=1.5 / 255)


def test_undecodable_image_names_file_and_frame(tmp_path):
    _write_folder(tmp_path, _grey_frames(2))
    (tmp_path / "frame_003.png").write_bytes(b"not a png at all")
    src = open_frames(tmp_path)
    assert len(src) == 3
    with pytest.raises(FrameError, match=r"frame_003\.png \(frame 2\): cannot decode image \(expected PNG/JPEG/TIFF/BMP; "
                                         r"a truncated or damaged file\?\)"):
        src[2]


def test_undecodable_first_image_fails_at_open(tmp_path):
    (tmp_path / "frame_001.png").write_bytes(b"")
    with pytest.raises(FrameError, match=r"camera A: .*frame_001\.png \(frame 0\): empty file \(0 bytes"):
        open_frames(tmp_path, camera="A")


def test_frames_of_another_format_than_frame_0_are_refused(tmp_path):
    _write_folder(tmp_path, _grey_frames(3))
    p = sorted(tmp_path.glob("*.png"))[1]
    assert cv2.imwrite(str(p), (cv2.imread(str(p), cv2.IMREAD_UNCHANGED).astype(np.uint16) * 257))
    src = open_frames(tmp_path, camera="A")
    src[0], src[2]
    with pytest.raises(FrameError, match=r"\(frame 1\): 16-bit grey, but frame 0 is 8-bit grey \(expected every "
                                         r"frame of a camera in one format"):
        src[1]


def test_size_change_names_file_and_both_sizes(tmp_path):
    _write_folder(tmp_path, _grey_frames(2))
    assert cv2.imwrite(str(tmp_path / "frame_003.png"), np.zeros((10, 12), np.uint8))
    src = open_frames(tmp_path, camera="A")
    with pytest.raises(FrameError, match=r"^camera A: .*frame_003\.png: frame 2 is 12x10 px, expected 32x24 px"):
        list(src.iter_frames())


def test_unsupported_pixel_type():
    with pytest.raises(FrameError, match=r"x\.tif: unsupported pixel type float64"):
        to_grey_float32(np.zeros((2, 2)), name="x.tif")
    with pytest.raises(FrameError, match=r"unsupported image shape \(2, 2, 2\)"):
        to_grey_float32(np.zeros((2, 2, 2), np.uint8))


def test_conversion_does_not_mutate_input():
    img = np.full((3, 3, 3), 7, np.uint8)
    before = img.copy()
    to_grey_float32(img)
    assert_array_equal(img, before)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda p: p / "nothing", r"nothing: not found \(expected a folder of frame images or a video file\)"),
        (lambda p: _write_folder(p / "d", _grey_frames(1)) / "frame_001.png", r"frame_001\.png: a single image"),
    ],
    ids=["missing", "single-image"],
)
def test_open_frames_errors(tmp_path, make, match):
    with pytest.raises(FrameError, match=match):
        open_frames(make(tmp_path))


# --- FrameSource indexing and iteration -------------------------------------------------------


def test_iter_frames_forward_backward_and_steps(tmp_path):
    imgs = _grey_frames(5)
    src = open_frames(_write_folder(tmp_path, imgs))
    assert [i for i, _ in src.iter_frames()] == [0, 1, 2, 3, 4]
    assert [i for i, _ in src.iter_frames(step=-1)] == [4, 3, 2, 1, 0]
    assert [i for i, _ in src.iter_frames(3, step=-1)] == [3, 2, 1, 0]
    assert [i for i, _ in src.iter_frames(3, 0, -1)] == [3, 2, 1]
    assert [i for i, _ in src.iter_frames(1, 5, 2)] == [1, 3]
    for i, frame in src.iter_frames(4, None, -2):
        assert_array_equal(frame, src[i])


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(step=0), ValueError, r"step: expected a non-zero integer"),
        (dict(start=5), ValueError, r"start: expected a frame index 0\.\.4, got 5"),
        (dict(start=-1), ValueError, r"start: expected a frame index 0\.\.4, got -1"),
        (dict(stop=6), ValueError, r"stop: expected None or 0\.\.5, got 6"),
        (dict(step=1.5), TypeError, r"step: expected an integer, got float"),
        (dict(start="0"), TypeError, r"start: expected an integer, got str"),
    ],
)
def test_iter_frames_bad_arguments(kwargs, error, match):
    src = ArrayFrames(np.zeros((5, 2, 2)))
    with pytest.raises(error, match=match):
        next(src.iter_frames(**kwargs))


def test_getitem_bad_index():
    src = ArrayFrames(np.zeros((3, 2, 2)))
    with pytest.raises(IndexError, match=r"frame index: expected -3\.\.2 for 3 frames, got 3"):
        src[3]
    with pytest.raises(TypeError, match=r"frame index: expected an integer, got float"):
        src[1.0]
    assert src[np.int64(-3)].shape == (2, 2)


def test_array_frames_scales_integers_and_validates():
    src = ArrayFrames([np.full((2, 3), 255, np.uint8), np.zeros((2, 3))])
    assert_array_equal(src[0], 1.0)
    assert src[1].dtype == np.float32
    with pytest.raises(FrameError, match=r"frames: expected at least one frame"):
        ArrayFrames([])
    with pytest.raises(FrameError, match=r"frames\[0\]: expected a 2-D grey image"):
        ArrayFrames([np.zeros((2, 3, 3))])
    with pytest.raises(FrameError, match=r"frames\[1\]: expected a 3x2 px 2-D image"):
        ArrayFrames([np.zeros((2, 3)), np.zeros((3, 3))])[1]
    with pytest.raises(FrameError, match=r"frames\[0\]: expected float, uint8 or uint16 samples, got int64"):
        ArrayFrames([np.zeros((2, 3), np.int64)])[0]


# --- video ----------------------------------------------------------------------------------


@pytest.fixture
def ffv1_video(tmp_path):
    imgs = _grey_frames(40, shape=(24, 32), seed=3)
    return _write_video(tmp_path / "clip.avi", imgs, "FFV1"), imgs


def test_ffv1_video_round_trip_is_exact(ffv1_video):
    path, imgs = ffv1_video
    with open_frames(path) as src:
        assert isinstance(src, VideoFrames)
        assert len(src) == 40 and src.image_size == (32, 24) and src.path == path
        seen = [i for i, _ in src.iter_frames()]
        assert seen == list(range(40))
        for i, frame in src.iter_frames():
            # FFV1 is lossless and the BGR channels are equal, so grey = value / 255
            assert_allclose(frame, imgs[i] / 255.0, rtol=0, atol=1e-6)


def test_video_random_access_and_backward_iteration(ffv1_video, monkeypatch):
    path, imgs = ffv1_video
    src = open_frames(path)
    for i in [30, 2, 3, 39, 0, 21, 5]:  # back and forth: seeks and grabs
        assert_allclose(src[i], imgs[i] / 255.0, atol=1e-6)
    # small blocks so that the backward pass spans several seek blocks
    monkeypatch.setattr(video_mod, "_VIDEO_BLOCK_BYTES", 7 * imgs[0].size * 3)
    back = list(src.iter_frames(step=-1))
    assert [i for i, _ in back] == list(range(39, -1, -1))
    for i, frame in back:
        assert_allclose(frame, imgs[i] / 255.0, atol=1e-6)
    assert [i for i, _ in src.iter_frames(35, 20, -3)] == [35, 32, 29, 26, 23]


@pytest.mark.parametrize("fourcc, ext", [("MJPG", "avi"), ("mp4v", "mp4")])
def test_lossy_video_random_access_matches_sequential(tmp_path, fourcc, ext):
    rng = np.random.default_rng(5)
    base = cv2.GaussianBlur(rng.integers(0, 256, (48, 64), dtype=np.uint8), (0, 0), 2)
    imgs = [np.roll(base, 2 * i, axis=1) for i in range(30)]
    path = _write_video(tmp_path / f"clip.{ext}", imgs, fourcc)
    src = open_frames(path)
    assert len(src) == 30
    sequential = [f for _, f in src.iter_frames()]
    for i, frame in enumerate(sequential):
        # lossy codecs: within a few grey levels of what was written
        assert np.abs(frame - imgs[i] / 255.0).mean() < 4 / 255
    for i in [25, 3, 17, 0, 29, 10]:
        # a seek (key frame + decoding forward) yields the same decoded frame
        assert_allclose(src[i], sequential[i], atol=1e-6)
    for i, frame in src.iter_frames(step=-1):
        assert_allclose(frame, sequential[i], atol=1e-6)


def test_inexact_seek_falls_back_to_decoding_from_the_start(ffv1_video):
    path, imgs = ffv1_video
    src = open_frames(path)
    src[0]
    # Pretend the file's time stamps disagree with what a seek lands on (as
    # with some variable-frame-rate files): the seek check must notice.
    src._stamps_ms = src._stamps_ms + 0.5
    assert_allclose(src[30], imgs[30] / 255.0, atol=1e-6)
    assert not src._seek_ok
    for i in [4, 33, 12, 39]:  # back (reopen), far ahead (decode through), back, ahead
        assert_allclose(src[i], imgs[i] / 255.0, atol=1e-6)


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", r"bad\.avi: cannot open video"),
        (b"RIFF" + b"\x00" * 400, r"bad\.avi: cannot (open video|decode the first frame)"),
        (b"garbage" * 200, r"bad\.avi: cannot (open video|decode the first frame)"),
    ],
    ids=["empty", "broken-header", "garbage"],
)
def test_unreadable_video(tmp_path, content, match):
    path = tmp_path / "bad.avi"
    path.write_bytes(content)
    with pytest.raises(FrameError, match=match):
        open_frames(path, camera="C")


def test_text_file_is_not_a_video(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("hello")
    with pytest.raises(FrameError, match=r"^camera A: .*notes\.txt: cannot (open video|decode the first frame)"):
        open_frames(path, camera="A")


def test_truncated_video_counts_decodable_frames(tmp_path):
    imgs = _grey_frames(30, shape=(24, 32), seed=1)
    path = _write_video(tmp_path / "clip.avi", imgs, "MJPG")
    data = path.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: len(data) // 2])
    src = open_frames(cut)
    # the frame count comes from decoding, not from the (now wrong) header
    assert 0 < len(src) < 30
    assert [i for i, _ in src.iter_frames()] == list(range(len(src)))


def test_a_dropped_frame_keeps_its_index_and_names_itself(tmp_path):
    images = _grey_frames(6)
    folder = _write_folder(tmp_path / "A", images)  # frame_001 .. frame_006
    (folder / "frame_004.png").unlink()  # frame index 3 dropped
    src = ImageFolderFrames(folder, camera="A")
    assert len(src) == 6  # the later frames stay at their instants
    assert_array_equal(np.round(src[4] * 255).astype(np.uint8), images[4])
    with pytest.raises(FrameError, match=r"camera A: .*: frame 3 is missing \(no file numbered 4"):
        src[3]


def test_numbering_without_a_common_step_is_kept_as_it_is(tmp_path):
    folder = tmp_path / "B"
    folder.mkdir()
    for n, img in zip((0, 2, 5), _grey_frames(3)):  # steps 2 and 3: no dropped-frame pattern
        cv2.imwrite(str(folder / f"f{n}.png"), img)
    assert len(ImageFolderFrames(folder)) == 3
