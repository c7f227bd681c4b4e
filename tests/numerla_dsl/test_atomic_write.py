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


# ---------------------------------------------------------------- what a rename alone gets wrong (issue 19)

from numerla_dsl.atomic_write import ChangedSinceRead, UnsafeWrite  # noqa: E402


def test_a_device_node_is_refused_and_left_a_device(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("making a device node needs root")
    node = tmp_path / "null"
    os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # a clone of /dev/null
    with pytest.raises(UnsafeWrite, match="character device"):
        atomic_write_text(node, "{}")
    assert stat.S_ISCHR(node.stat().st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["null"]


def test_a_fifo_is_refused_and_left_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(UnsafeWrite, match="FIFO"):
        atomic_write_bytes(fifo, b"x")
    assert stat.S_ISFIFO(fifo.stat().st_mode)


def test_a_symlink_stays_a_link_and_its_target_is_written(tmp_path):
    real = tmp_path / "real.ssc"
    real.write_text("old")
    link = tmp_path / "link.ssc"
    link.symlink_to(real.name)
    written = atomic_write_text(link, "new")
    assert link.is_symlink() and real.read_text() == "new" and written == real.resolve()


def test_hard_links_are_kept(tmp_path):
    a = tmp_path / "a.ssc"
    a.write_text("old")
    b = tmp_path / "b.ssc"
    os.link(a, b)
    atomic_write_text(a, "new")
    assert b.read_text() == "new" and a.stat().st_ino == b.stat().st_ino and a.stat().st_nlink == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.ssc", "b.ssc"]


def test_a_read_only_file_of_another_user_is_untouched(tmp_path):
    """The issue's case: 0444, someone else's, in a world-writable folder."""
    os.chmod(tmp_path, 0o777)
    f = tmp_path / "theirs.ssc"
    f.write_text("theirs")
    os.chmod(f, 0o444)
    if os.geteuid() == 0:
        os.chown(f, 12345, 12345)
    before = f.stat()
    with pytest.raises(PermissionError, match="read-only"):
        atomic_write_text(f, "mine")
    after = f.stat()
    assert f.read_text() == "theirs" and (after.st_uid, after.st_ino, after.st_mode) == (before.st_uid, before.st_ino, before.st_mode)


def test_a_writable_file_of_another_user_keeps_its_owner(tmp_path):
    f = tmp_path / "shared.ssc"
    f.write_text("old")
    os.chmod(f, 0o666)
    if os.geteuid() == 0:
        os.chown(f, 12345, 12345)
    owner = (f.stat().st_uid, f.stat().st_gid)
    atomic_write_text(f, "new")
    assert f.read_text() == "new" and (f.stat().st_uid, f.stat().st_gid) == owner
    assert stat.S_IMODE(f.stat().st_mode) == 0o666


def test_expected_refuses_a_file_changed_since_it_was_read(tmp_path):
    f = tmp_path / "rules.ssc"
    f.write_text("as read")
    f.write_text("edited meanwhile")
    with pytest.raises(ChangedSinceRead):
        atomic_write_text(f, "synthesised", expected="as read")
    assert f.read_text() == "edited meanwhile"
    assert [p.name for p in tmp_path.iterdir()] == ["rules.ssc"]
    atomic_write_text(f, "synthesised", expected="edited meanwhile")
    assert f.read_text() == "synthesised"
    f.unlink()
    with pytest.raises(ChangedSinceRead):
        atomic_write_text(f, "x", expected="synthesised")
    assert not f.exists()
