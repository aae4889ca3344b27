"""Writing files: atomically, with the permissions the user's umask gives, one clear error.

Every file tbtc creates goes through :func:`atomic_path` (or :func:`atomic_write`): the
content is written to a hidden temporary file in the target's folder, flushed to disk,
given the mode a plain ``open(path, "w")`` would give (``0o666 & ~umask``, or the mode of
the file it replaces) and renamed over the target, so a reader sees the old file or the
new one, never half of one.  On any failure — an exception, a full disk, Ctrl-C — the
temporary file is removed and the target is left as it was.

A target that exists and is not a regular file (``/dev/null``, ``/dev/stdout``, a FIFO) is
written in place: renaming over a device would replace it.  A symbolic link stays one:
the file it points to is replaced.

A path that cannot be written raises :class:`~tbtc.errors.UsageError` naming that path
(never the temporary file) and saying why: a folder, a missing folder, no permission.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> atomic_write(d / "a.txt", "hello\\n")
>>> (d / "a.txt").read_text()
'hello\\n'
>>> sorted(p.name for p in d.iterdir())
['a.txt']
"""
from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
from pathlib import Path
from typing import Iterator

from tbtc.errors import UsageError

__all__ = ["atomic_path", "atomic_write", "check_output", "creation_mode", "remove_temporaries"]


def creation_mode() -> int:
    """``0o666 & ~umask``: the mode ``open(path, "w")`` gives a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _why(err: OSError) -> str:
    return err.strerror or type(err).__name__


def check_output(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path, or :class:`UsageError` when no file can be written there.

    Called before long work (a repair, a compilation) so that a mistyped output fails at
    once; :func:`atomic_path` reports the same problems if they appear later.
    """
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"cannot write {str(p)!r}: it is a folder", None,
                         f"name a file in it, e.g. {str(p / 'out')!r}")
    if p.exists() and not p.is_file():
        return p                                   # a device or FIFO: written in place
    parent = p.parent
    if not parent.exists():
        raise UsageError(f"cannot write {str(p)!r}: the folder {str(parent)!r} does not exist",
                         None, "create the folder first, or name a file in an existing one")
    if not parent.is_dir():
        raise UsageError(f"cannot write {str(p)!r}: {str(parent)!r} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"cannot write {str(p)!r}: no permission to create files in "
                         f"{str(parent)!r}", None, "name a file in a folder you can write")
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """A temporary path beside ``path``; on leaving the block it replaces ``path``.

    ``suffix`` (default: ``path``'s own) ends the temporary name, for writers that pick a
    format from it (HiGHS, matplotlib).  The caller writes the file at the yielded path.
    """
    target = Path(path)
    if target.is_symlink():
        target = target.resolve()                  # replace the file, keep the link
    if target.exists() and not target.is_file() and not target.is_dir():
        try:
            yield target                           # a device or FIFO: no rename over it
        except OSError as err:                     # /dev/full: "No space left on device"
            raise UsageError(f"cannot write {str(target)!r}: {_why(err)}") from None
        return
    check_output(target)
    try:
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                    suffix=suffix if suffix is not None else
                                    (target.suffix or ".tmp"))
    except OSError as err:
        raise UsageError(f"cannot write {str(target)!r}: cannot create a file in "
                         f"{str(target.parent)!r} ({_why(err)})") from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        _sync(tmp)
        try:
            mode = stat.S_IMODE(target.stat().st_mode) if target.is_file() else creation_mode()
        except OSError:
            mode = creation_mode()
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise UsageError(f"cannot write {str(target)!r}: {_why(err)}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _sync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike[str], data: str | bytes,
                 encoding: str = "utf-8", suffix: str | None = None) -> None:
    """Write ``data`` (text in ``encoding``, or bytes) to ``path`` atomically (``suffix``:
    the temporary file's, as in :func:`atomic_path`)."""
    raw = data.encode(encoding) if isinstance(data, str) else data
    with atomic_path(path, suffix) as tmp:
        with open(tmp, "wb") as f:
            f.write(raw)


def remove_temporaries(path: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files that :func:`atomic_path` makes for ``path`` (also one
    nested in another: a writer that is itself atomic), left by a process that was killed
    while writing; returns those removed."""
    target = Path(path)
    # mkstemp names: prefix, 8 characters of [a-z0-9_], suffix
    own = re.compile(r"\.{1,2}" + re.escape(target.name) + r"\.[a-z0-9_]{8}(\..*)?")
    removed = []
    try:
        names = os.listdir(target.parent)
    except OSError:
        return removed
    for name in names:
        if own.fullmatch(name):
            p = target.parent / name
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed
