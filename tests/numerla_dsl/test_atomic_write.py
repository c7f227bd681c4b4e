import os
import stat

import pytest

from numerla_dsl.atomic_write import atomic_write_bytes, atomic_write_text


def test_new_file_gets_umask_permissions_and_no_temp_is_left(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "hello")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").read_text() == "hello"
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_existing_file_keeps_its_mode_and_is_replaced_whole(tmp_path):
    f = tmp_path / "b.txt"
    f.write_text("old")
    os.chmod(f, 0o640)
    atomic_write_bytes(f, b"new")
    assert f.read_bytes() == b"new" and stat.S_IMODE(f.stat().st_mode) == 0o640


def test_failed_write_leaves_the_old_file_and_no_temp(tmp_path, monkeypatch):
    f = tmp_path / "c.txt"
    f.write_text("keep me")

    def boom(*_a, **_k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        atomic_write_text(f, "lost")
    assert f.read_text() == "keep me"
    assert [p.name for p in tmp_path.iterdir()] == ["c.txt"]
