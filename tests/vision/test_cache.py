"""Tests of vision.CachedFrames: decode once, lossless, reusable across objects."""

import cv2
import numpy as np
from numpy.testing import assert_array_equal

from vision import ArrayFrames, CachedFrames, ImageFolderFrames


class _Counting(ArrayFrames):
    def __init__(self, frames):
        super().__init__(frames)
        self.reads = 0

    def _read(self, index):
        self.reads += 1
        return super()._read(index)


def _frames8(rng):
    return (rng.integers(0, 256, (4, 6, 5)) / 255.0).astype(np.float32)


def test_each_frame_is_decoded_once_and_8_bit_values_come_back_exactly():
    rng = np.random.default_rng(0)
    src = _Counting(_frames8(rng))
    cached = CachedFrames(src)
    first = [f.copy() for _, f in cached.iter_frames()]
    again = [f for _, f in cached.iter_frames(step=-1)][::-1]
    assert src.reads == 4 and cached.decoded == 4
    # 8-bit grey levels survive the 16-bit cache exactly (v/255 == 257 v/65535)
    for a, b, c in zip(first, again, _frames8(np.random.default_rng(0))):
        assert_array_equal(a, b)
        assert_array_equal(np.round(a * 255), np.round(c * 255))
    cached.close()


def test_a_named_cache_is_reused_by_the_next_object_of_the_same_files(tmp_path):
    rng = np.random.default_rng(1)
    frames = _frames8(rng)
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, f in enumerate(frames):
        cv2.imwrite(str(folder / f"f{i:03d}.png"), np.round(f * 255).astype(np.uint8))
    path = tmp_path / "cam.raw"
    a = CachedFrames(ImageFolderFrames(folder), cache_path=path)
    _ = [f for _, f in a.iter_frames()]
    a.close()
    b = CachedFrames(ImageFolderFrames(folder), cache_path=path)
    got = [f for _, f in b.iter_frames()]
    assert b.decoded == 0  # read from the cache, not decoded again
    assert_array_equal(np.round(np.stack(got) * 255), np.round(frames * 255))
    b.close()
    # a changed file invalidates the record: decoded again
    cv2.imwrite(str(folder / "f002.png"), np.zeros((6, 5), np.uint8))
    c = CachedFrames(ImageFolderFrames(folder), cache_path=path)
    assert_array_equal(c[2], 0.0)
    assert c.decoded == 1
    c.close()
    # sources not read from files (arrays) are never recognised again
    d = CachedFrames(_Counting(frames), cache_path=path)
    _ = d[0]
    assert d.decoded == 1
    d.close()
