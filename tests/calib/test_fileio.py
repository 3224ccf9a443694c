import os

import pytest

from calib import atomic_write_bytes, atomic_write_text


def test_atomic_write_replaces_and_leaves_no_temporaries(tmp_path):
    p = tmp_path / "out.csv"
    atomic_write_text(p, "a\n")
    atomic_write_text(p, "b\n")
    assert p.read_text() == "b\n"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]


def test_failed_write_keeps_old_file(tmp_path, monkeypatch):
    p = tmp_path / "out.csv"
    atomic_write_text(p, "old\n")

    def broken_replace(src, dst):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_bytes(p, b"new\n")
    monkeypatch.undo()
    assert p.read_text() == "old\n"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]


def test_type_errors(tmp_path):
    with pytest.raises(TypeError, match="text"):
        atomic_write_text(tmp_path / "x", b"bytes")
    with pytest.raises(TypeError, match="data"):
        atomic_write_bytes(tmp_path / "x", "str")
