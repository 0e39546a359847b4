"""Every file the package writes: atomically, under the user's umask, with temp names unique to the writer.

A reader sees the old file or the new one, never a partial one; a temp file
is named ``.tmp-<stem>-<random><extension>`` in the target's folder, so two writers never
share one. :class:`FolderLock` keeps a second driver (a comparison, a
reproduction, a training run) out of a folder that one is using.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
import tempfile
import time
from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import Any

TEMP_PREFIX = ".tmp-"
LOCK_NAME = ".lock"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def replacing(path: str | PathLike[str]) -> Iterator[str]:
    """Yield a unique temp path next to ``path``; on success give it the umask's mode and rename it onto ``path``.

    For writers that want a file name (matplotlib, video encoders). On an error the temp file is removed and
    ``path`` is left as it was.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    name = os.path.basename(path)
    # The random part before the extension: writers such as ffmpeg pick the format from it.
    stem, ext = os.path.splitext(name)
    fd, tmp = tempfile.mkstemp(prefix=f"{TEMP_PREFIX}{stem}-", suffix=ext, dir=folder)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a shared results folder needs the umask's mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def read_json(path: str | PathLike[str], what: str, remedy: str) -> Any:
    """The JSON in ``path``; a missing, unreadable or corrupt file is a ValueError naming it, ``what`` it should
    be and ``remedy``, what to do about it."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{os.fspath(path)} does not exist: no {what} there") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{os.fspath(path)} is not a valid {what} ({err}); {remedy}") from None


def write_bytes(path: str | PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a unique temp file in the same folder, fsync, then rename."""
    with replacing(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def write_text(path: str | PathLike[str], text: str) -> None:
    """:func:`write_bytes` of ``text`` as UTF-8."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | PathLike[str], data: Any) -> None:
    """Serialise first (so a failure leaves the old file), then :func:`write_text`."""
    write_text(path, json.dumps(data, separators=(",", ":"), allow_nan=False))


def remove_stale_temps(folder: str | PathLike[str]) -> int:
    """Delete the temp files a killed writer left in ``folder``; call it only while holding its :class:`FolderLock`."""
    n = 0
    for stale in Path(folder).glob(f"{TEMP_PREFIX}*"):
        with contextlib.suppress(FileNotFoundError):
            stale.unlink()
            n += 1
    return n


class FolderBusy(RuntimeError):
    """Another process holds the folder's lock."""


class FolderLock:
    """An exclusive lock on a folder for one driver process, held from ``__enter__`` to ``__exit__``.

    The lock is an ``flock`` on ``<folder>/.lock``, which holds the owner's pid, host and command line; the
    kernel drops it when the owner dies, so a lock left by a dead process is simply taken over. A second
    process gets :class:`FolderBusy` at once, naming the folder and the owner.
    """

    def __init__(self, folder: str | PathLike[str]) -> None:
        self.folder = Path(folder)
        self._fd: int | None = None

    def __enter__(self) -> FolderLock:
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / LOCK_NAME
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "another process"
            os.close(fd)
            raise FolderBusy(
                f"{self.folder} is in use by {owner}; wait for it to finish (or stop it), or choose another folder"
            ) from None
        me = f"process {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}"
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{me}: {' '.join(sys.argv)}\n".encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
