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


def test_atomic_write_gives_new_files_the_umask_mode_and_keeps_an_old_files_mode(tmp_path):
    import stat

    from calib.fileio import _umask

    new = atomic_write_text(tmp_path / "new.csv", "a\n")
    assert stat.S_IMODE(new.stat().st_mode) == 0o666 & ~_umask()  # as open() would make it, not mkstemp's 0600
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert stat.S_IMODE(new.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)
    (tmp_path / "old.csv").write_text("x")
    (tmp_path / "old.csv").chmod(0o640)
    atomic_write_text(tmp_path / "old.csv", "y\n")
    assert stat.S_IMODE((tmp_path / "old.csv").stat().st_mode) == 0o640
