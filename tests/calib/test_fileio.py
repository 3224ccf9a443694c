import os

import pytest

from calib import atomic_write_bytes, atomic_write_lines, atomic_write_text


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


def test_atomic_write_lines_equals_the_joined_text_for_any_chunk_size(tmp_path):
    lines = [f"{i},{i * i},é" for i in range(10)]
    want = "\n".join(lines) + "\n"
    for chunk in (1, 3, 10, 4096):  # chunk boundaries inside, at and beyond the end
        p = atomic_write_lines(tmp_path / f"c{chunk}.csv", iter(lines), chunk_lines=chunk)
        assert p.read_text(encoding="utf-8") == want
    assert sorted(os.listdir(tmp_path)) == ["c1.csv", "c10.csv", "c3.csv", "c4096.csv"]


def test_atomic_write_lines_that_fail_half_way_keep_the_old_file(tmp_path):
    p = tmp_path / "out.csv"
    atomic_write_text(p, "old\n")

    def lines():
        yield from (f"row {i}" for i in range(5))  # more than a chunk is on disk when it fails
        raise ValueError("bad row (simulated)")

    with pytest.raises(ValueError, match="bad row"):
        atomic_write_lines(p, lines(), chunk_lines=2)
    assert p.read_text() == "old\n"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]


@pytest.mark.parametrize("lines, kw, err, match", [
    ("a\nb\n", {}, TypeError, "lines: expected an iterable of str lines, got str"),
    ([b"a"], {}, TypeError, "lines: expected str lines, got bytes"),
    (["a"], {"chunk_lines": 0}, ValueError, "chunk_lines: expected a positive int, got 0"),
    (["a"], {"chunk_lines": True}, ValueError, "chunk_lines: expected a positive int, got True"),
])
def test_atomic_write_lines_bad_input(tmp_path, lines, kw, err, match):
    with pytest.raises(err, match=match):
        atomic_write_lines(tmp_path / "x.csv", lines, **kw)
    assert os.listdir(tmp_path) == []
