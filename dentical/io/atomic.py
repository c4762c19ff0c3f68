"""File output that never costs the user data.

* A regular file is written through a temporary file in the same directory and renamed into
  place, so a reader never sees a half-written file, even after a crash, and a failure leaves
  the old file as it was.
* A symbolic link is followed: its target is replaced, the link stays a link.
* A pipe, FIFO, terminal or other device (``-o /dev/stdout``) is written into, never replaced.
* A directory is refused.

Errors name the user's path, never the temporary file.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from dentical.errors import InputError

__all__ = ["atomic_open", "output_kind", "same_file", "write_bytes_atomic", "write_text_atomic"]


def output_kind(path: str | os.PathLike) -> str:
    """``"file"`` (regular or absent), ``"stream"`` (pipe, FIFO, device) or ``"directory"``."""
    try:
        mode = os.stat(path).st_mode  # follows symbolic links
    except FileNotFoundError:
        return "file"
    except OSError:
        return "file"  # let the write itself report it, naming the path
    if stat.S_ISDIR(mode):
        return "directory"
    if stat.S_ISREG(mode):
        return "file"
    return "stream"


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True when two paths name the same existing file (through links, ``..`` and so on)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open ``path`` for writing; see the module docstring for what happens to each kind.

    On an exception a regular file is left untouched and the temporary file is removed.

    Raises
    ------
    InputError
        ``path`` is a directory.
    OSError
        The write failed; ``filename`` is ``path``, not the temporary file.
    """
    user_path = os.fspath(path)
    kind = output_kind(user_path)
    if kind == "directory":
        raise InputError(f"{user_path}: is a directory, expected a file name")
    if kind == "stream":
        with open(user_path, mode, **kwargs) as fh:
            yield fh
        return
    target = Path(os.path.realpath(user_path))  # through symbolic links to the real file
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise _named(exc, user_path) from None
    try:
        # mkstemp makes the file 0600; give it the mode an ordinary open() would (or the old one)
        try:
            mode_bits = target.stat().st_mode & 0o7777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode_bits = 0o666 & ~umask
        os.chmod(tmp, mode_bits)
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _named(exc, user_path) from None
        raise


def _named(exc: OSError, path: str) -> OSError:
    """The same error, naming the user's path instead of a temporary file."""
    return type(exc)(exc.errno, exc.strerror or str(exc), path)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` as :func:`atomic_open` does."""
    with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` as :func:`atomic_open` does."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
