"""Reading a file the user named, safely: a regular file of bounded size, or a refusal.

Specs and traces are read through :func:`read_bounded`, so that ``/dev/zero``,
``/dev/urandom``, a FIFO or a huge file gives a one-line reason instead of a hang
or an exhausted memory.  The file is opened once, non-blocking (opening a FIFO
without a writer would otherwise wait forever), and checked on the open
descriptor, so what is checked is what is read.  Files of ``/proc`` report size 0
and are then cut at the limit while being read.
"""
from __future__ import annotations

import errno
import os
import stat

__all__ = ["FileRefused", "read_bounded", "size_text"]

_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | \
    getattr(os, "O_BINARY", 0)
_CHUNK = 1 << 20


class FileRefused(Exception):
    """The file cannot or must not be read; ``reason`` is a phrase such as "no such file"."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def size_text(n: int) -> str:
    """``4194304`` → ``"4 MiB"``: sizes in messages, in the unit a person reads."""
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"


def read_bounded(path: str | os.PathLike[str], limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them, else :class:`FileRefused`.

    >>> read_bounded("/dev/zero", 10)
    Traceback (most recent call last):
    ...
    tbtc.files.FileRefused: it is a device, not a regular file
    """
    try:
        fd = os.open(path, _FLAGS)
    except FileNotFoundError:
        raise FileRefused("no such file") from None
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise FileRefused("its symlinks form a loop") from None
        raise FileRefused(err.strerror or str(err)) from None
    except ValueError:                      # an embedded NUL byte
        raise FileRefused("the path is not a valid file name") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise FileRefused("it is a folder, not a file")
        if not stat.S_ISREG(st.st_mode):
            kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a socket" if \
                stat.S_ISSOCK(st.st_mode) else "a device"
            raise FileRefused(f"it is {kind}, not a regular file")
        if st.st_size > limit:
            raise FileRefused(f"it is {size_text(st.st_size)}; files of at most "
                              f"{size_text(limit)} are read")
        parts, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(_CHUNK, limit + 1 - total))
            if not chunk:
                break
            parts.append(chunk)
            total += len(chunk)
        if total > limit:
            raise FileRefused(f"it is larger than {size_text(limit)}, the most that is read")
        return b"".join(parts)
    except OSError as err:
        raise FileRefused(err.strerror or str(err)) from None
    finally:
        os.close(fd)
