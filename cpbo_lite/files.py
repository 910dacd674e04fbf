"""Safe updates of shared files: advisory locks, atomic replacement, and the one file hash.

Several processes may write the project's outputs at once (two sweeps on one results folder,
notebooks recording their numbers), and any of them may be killed at any moment. A writer
that reads, changes and writes a shared file holds its :func:`lock` throughout, so no update
is lost (an ``flock`` lock, which the kernel releases when its holder dies; re-entrant within
a thread). A file is written to a temporary name in its own folder, flushed and renamed over
the old one (:func:`atomic_write_bytes`), and a folder is swapped in one step
(:func:`replace_dir`), so a reader sees the old content or the new one, never a mix or
nothing. :func:`file_sha256` is the project's one file hash (the cache keys, the inputs' pins,
the FMU's record).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import hashlib
import os
import re
import secrets
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path

#: Mode of the files the project writes for others to read (``rw-r--r--``).
FILE_MODE: int = 0o644


_SHA256_MEMO: dict[tuple[str, int, int], str] = {}


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes, memoised on its resolved path, inode, modification and
    status-change times [ns] and size (a file rewritten or replaced since is hashed again,
    even within one tick of a coarse modification-time clock: its status change counts too).

    Raises
    ------
    IsADirectoryError when ``path`` is a folder; FileNotFoundError when it does not exist.
    """
    p = Path(path)
    if p.is_dir():
        raise IsADirectoryError(f"{p} is a folder, not a file")
    if not p.is_file():
        raise FileNotFoundError(f"{p} does not exist")
    st = p.stat()
    memo = (str(p.resolve()), st.st_ino, st.st_mtime_ns, st.st_ctime_ns, st.st_size)
    if memo not in _SHA256_MEMO:
        h = hashlib.sha256()
        with open(p, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        _SHA256_MEMO[memo] = h.hexdigest()
    return _SHA256_MEMO[memo]


class LockBusyError(BlockingIOError):
    """A lock asked for without waiting is held by another process (or thread)."""


# lock path -> (fd, depth) per thread: re-entrant within a thread, exclusive across threads
# (each thread opens its own file description) and processes
_held = threading.local()


@contextlib.contextmanager
def lock(path: str | Path, *, wait: bool = True) -> Iterator[Path]:
    """Hold the exclusive ``flock`` lock of the lock file ``path`` (created if missing).

    Parameters
    ----------
    path : the lock file; its folder must exist. The file is never deleted (deleting a lock
        file while another process waits on it would let two holders in).
    wait : block until the lock is free; with False, raise :class:`LockBusyError` at once
        when another process or thread holds it.
    """
    p = Path(path)
    key = str(p.resolve())
    table: dict[str, list[int]] = _held.__dict__.setdefault("locks", {})
    if key in table:  # this thread holds it already
        table[key][1] += 1
        try:
            yield p
        finally:
            table[key][1] -= 1
        return
    fd = os.open(p, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, FILE_MODE)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError as e:
            raise LockBusyError(errno.EWOULDBLOCK, f"{p} is locked by another writer") from e
        table[key] = [fd, 1]
        try:
            yield p
        finally:
            del table[key]
    finally:
        os.close(fd)  # closing the file releases the lock


_TEMP = re.compile(r"^\.(?P<name>.+)\.tmp-(?P<pid>\d+)-[0-9a-f]+$")


def temp_name(name: str) -> str:
    """A hidden temporary name next to ``name``: ``.<name>.tmp-<pid>-<random>``; a writer
    killed before its rename leaves such a name behind (see :func:`temp_owner`)."""
    return f".{name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"


def temp_owner(name: str) -> str | None:
    """The name a temporary name (:func:`temp_name`) was made for, or None when ``name`` is
    not one."""
    m = _TEMP.match(name)
    return m.group("name") if m else None


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically, readable by all (:data:`FILE_MODE`).

    The bytes go to a temporary file in the same folder, are flushed to disk, and the file
    is renamed over ``path``: a reader (or a crash) sees either the old file or the new one.
    """
    p = Path(path)
    tmp = p.with_name(temp_name(p.name))
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, FILE_MODE)
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), FILE_MODE)  # exactly FILE_MODE, whatever the umask
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(p.parent)
    return p


def write_synced(path: str | Path, data: bytes) -> None:
    """Write a new file and flush it to disk (for files inside a folder that is renamed into
    place afterwards: the folder's rename is the atomic step)."""
    with open(path, "xb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one atomic step (Linux ``renameat2``); False when unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]  # fmt: skip
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False  # e.g. a filesystem without RENAME_EXCHANGE
    raise OSError(err, f"cannot swap {a} and {b}: {os.strerror(err)}")


def replace_dir(new: str | Path, dest: str | Path) -> None:
    """Move the folder ``new`` to ``dest`` (same parent folder), replacing any folder there.

    When ``dest`` does not exist this is one rename. When it does, the two folders are
    swapped atomically (``renameat2(RENAME_EXCHANGE)``), so ``dest`` never goes missing, and
    the old content (now at ``new``) is deleted. Where the swap is not supported the old
    folder is renamed aside first, which leaves ``dest`` missing for the moment between two
    renames. Callers hold the lock of ``dest``.
    """
    new, dest = Path(new), Path(dest)
    try:
        os.rename(new, dest)
    except OSError as e:
        if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
            raise
        if not _exchange(new, dest):
            aside = dest.with_name(temp_name(dest.name))
            os.rename(dest, aside)
            os.rename(new, dest)
            new = aside
        shutil.rmtree(new, ignore_errors=True)
    _fsync_dir(dest.parent)
