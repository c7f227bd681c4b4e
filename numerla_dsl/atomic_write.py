"""Safe file writes: a temporary file in the same folder, fsync, then a rename, with the checks a
rename alone does not make.

The standard library has no atomic write, and the small packages that offer one (`atomicwrites`,
unmaintained since 2022; `safer`) replace whatever sits at the path: a device node, a FIFO, a
symlink or a hard link becomes a new regular file, and a read-only file or one owned by someone
else is silently rewritten. What a write does here (the documented contract):

* **A regular file** (or a new path) is written to a temporary file beside it, fsync'ed and renamed
  over it: readers see the old or the new content, never a mix. Its mode, owner and group are kept.
* **A symlink** is followed to the file it names, which is written (the link stays a link);
  `atomic_write_*` returns the path really written, so a command can say which.
* **Anything else** (a character or block device, a FIFO, a socket, a folder) is refused with
  `UnsafeWrite`; nothing at the path is touched.
* **A read-only file** (no write permission for the writer's class: owner, group or other) is
  refused with `PermissionError`, also when running as root (a formatter must not override a
  read-only mark).
* **A file with several hard links, or one whose owner cannot be kept** (someone else's file in a
  folder we may write to) is rewritten in place, on the same inode, after the new content has been
  written and fsync'ed to a temporary file (so a full disk fails before the file is touched). An
  in-place write is not atomic: a crash part-way can leave a mix of old and new bytes. That is the
  price of keeping the links and the owner; a rename would split the link or take the file over.
* **`expected`** (the bytes the caller read): the write is refused with `ChangedSinceRead` when the
  file no longer holds them (another writer got there first: a lost update otherwise). The check
  runs just before the rename; a writer in that last instant is not caught (no portable
  compare-and-swap on a path exists).

On any failure the temporary file is removed and the target is as it was.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path


class UnsafeWrite(OSError):
    """The path holds something that must not be replaced by a regular file."""


class ChangedSinceRead(UnsafeWrite):
    """The file changed between the caller's read and this write."""


_KINDS = (
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a directory"),
)


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _writable(st: os.stat_result) -> bool:
    """The permission bits of the writer's class allow writing (root included, see the module doc)."""
    if st.st_uid == os.geteuid():
        return bool(st.st_mode & stat.S_IWUSR)
    if st.st_gid == os.getegid() or st.st_gid in os.getgroups():
        return bool(st.st_mode & stat.S_IWGRP)
    return bool(st.st_mode & stat.S_IWOTH)


def resolve_target(path: str | os.PathLike[str]) -> tuple[Path, os.stat_result | None]:
    """(the path a write to `path` goes to, its stat or None when it does not exist yet).

    Raises `UnsafeWrite` for a non-regular file and `PermissionError` for a read-only one."""
    target = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return target, None
    if not stat.S_ISREG(st.st_mode):
        raise UnsafeWrite(errno.EINVAL, f"{_kind(st.st_mode)}, not a regular file; refusing to replace it", str(path))
    if not _writable(st):
        raise PermissionError(errno.EACCES, "the file is read-only; left untouched", str(path))
    return target, st


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *, expected: bytes | None = None) -> Path:
    """Write `data` to `path` as the module doc says; returns the path written (a symlink's target)."""
    target, st = resolve_target(path)
    if expected is not None and st is None:
        raise ChangedSinceRead(errno.ENOENT, "the file was removed since it was read; not written", str(path))
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    in_place = False
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if st is None:  # mkstemp makes 0600; a new file gets what open() would give it (0666 less the umask)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        else:
            os.chmod(tmp, st.st_mode & 0o7777)
            in_place = st.st_nlink > 1 or not _owner_kept(tmp, st)
        if expected is not None:
            _check_unchanged(target, expected, str(path))
        if in_place:
            _write_in_place(target, data)
            os.unlink(tmp)
        else:
            os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def atomic_write_text(
    path: str | os.PathLike[str], text: str, encoding: str = "utf-8", *, expected: str | None = None
) -> Path:
    """`atomic_write_bytes` of `text`; `expected`: the text the caller read (compared after decoding,
    a UTF-8 byte-order mark ignored, as `frontend.read_source` reads it)."""
    data = text.encode(encoding)
    if expected is None:
        return atomic_write_bytes(path, data)
    target, st = resolve_target(path)
    current = target.read_bytes() if st is not None else None
    if current is None or current.decode(encoding, errors="replace").removeprefix("\ufeff") != expected:
        raise ChangedSinceRead(errno.EAGAIN, "the file changed since it was read; not written", str(path))
    return atomic_write_bytes(path, data, expected=current)


def _owner_kept(tmp: str, st: os.stat_result) -> bool:
    """Give the temporary file the target's owner and group; False where that is not allowed."""
    mine = os.stat(tmp)
    if (mine.st_uid, mine.st_gid) == (st.st_uid, st.st_gid):
        return True
    try:
        os.chown(tmp, st.st_uid, st.st_gid)
    except OSError:
        return False
    os.chmod(tmp, st.st_mode & 0o7777)  # chown clears set-id bits
    return True


def _check_unchanged(target: Path, expected: bytes, shown: str) -> None:
    try:
        current = target.read_bytes()
    except FileNotFoundError:
        current = None
    if current != expected:
        raise ChangedSinceRead(errno.EAGAIN, "the file changed since it was read; not written", shown)


def _write_in_place(target: Path, data: bytes) -> None:
    fd = os.open(target, os.O_WRONLY)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.ftruncate(fd, len(data))
        os.fsync(fd)
    finally:
        os.close(fd)
