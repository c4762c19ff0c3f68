"""Atomic writes: a reader never sees a half-written file, and modes stay ordinary."""

from __future__ import annotations

import os

import pytest

from dentical.io.atomic import atomic_open, write_text_atomic


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    p = tmp_path / "out.json"
    write_text_atomic(p, "old")
    with pytest.raises(RuntimeError):
        with atomic_open(p) as fh:
            fh.write("half-")
            raise RuntimeError("crash mid-write")
    assert p.read_text() == "old"
    assert os.listdir(tmp_path) == ["out.json"]  # no temporary left behind


def test_atomic_write_uses_ordinary_file_mode(tmp_path):
    umask = os.umask(0o022)
    try:
        p = tmp_path / "new.csv"
        write_text_atomic(p, "a\n")
        assert (p.stat().st_mode & 0o777) == 0o644
        os.chmod(p, 0o600)
        write_text_atomic(p, "b\n")
        assert (p.stat().st_mode & 0o777) == 0o600  # an existing file keeps its mode
    finally:
        os.umask(umask)


def test_a_symlink_is_followed_not_replaced(tmp_path):
    real = tmp_path / "profiles" / "dentibot.toml"
    real.parent.mkdir()
    real.write_text("old")
    link = tmp_path / "current.toml"
    link.symlink_to(real)
    write_text_atomic(link, "new")
    assert link.is_symlink() and real.read_text() == "new"


def test_a_fifo_is_written_into_not_replaced(tmp_path):
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    write_text_atomic(fifo, "through the pipe\n")
    reader.join(5)
    assert got == ["through the pipe\n"]
    assert stat_is_fifo(fifo) and os.listdir(tmp_path) == ["pipe"]


def stat_is_fifo(p) -> bool:
    import stat

    return stat.S_ISFIFO(os.stat(p).st_mode)


def test_a_directory_is_refused(tmp_path):
    from dentical.errors import InputError

    with pytest.raises(InputError, match="is a directory"):
        write_text_atomic(tmp_path, "x")


def test_write_errors_name_the_users_path(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    os.chmod(d, 0o500)
    try:
        if os.access(d, os.W_OK):  # root ignores permissions: use a path under a file instead
            target = tmp_path / "a-file" / "x.json"
            (tmp_path / "a-file").write_text("")
        else:
            target = d / "x.json"
        with pytest.raises(OSError) as exc:
            write_text_atomic(target, "x")
        assert exc.value.filename == str(target) and ".tmp" not in str(exc.value)
    finally:
        os.chmod(d, 0o700)
