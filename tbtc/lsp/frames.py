"""The language server's input, read in bounded memory: the stdin that pygls reads frames from.

pygls reads a frame as header lines (``readline()``) and then the ``Content-Length`` bytes
the header claims (``read(n)``), so a client that claims 10¹¹ bytes would make it allocate
that much.  :class:`BoundedInput` stands between pygls and stdin, at those two calls:

* a header line is read at most :data:`MAX_HEADER_LINE` bytes at a time (an input without
  newlines is read in pieces, which pygls ignores as headers it does not know);
* a body of more than :data:`MAX_MESSAGE` bytes is not kept: it is read and dropped a
  piece at a time (so the next frame is found where the client put it), and pygls gets
  instead the notification :data:`REFUSED` ``{"bytes": n}``, which the server answers by
  telling the editor (``window/showMessage``) and keeps serving.

An input that ends inside a message, or whose header line has no end (``/dev/zero``),
stops the server with ``tbtc lsp``'s error (exit status 1), never a traceback.
"""
from __future__ import annotations

import json
import logging
from typing import BinaryIO

from tbtc.files import size_text

__all__ = ["BoundedInput", "MAX_MESSAGE", "MAX_HEADER_LINE", "REFUSED", "refusal"]

MAX_MESSAGE = 64 << 20
"""Bytes of one message body (a document's whole text travels in one message; a spec is at
most 4 MiB, which JSON escapes make at most about 24 MiB)."""
MAX_HEADER_LINE = 1 << 16
"""Bytes of one header line read at once (``Content-Length: 123`` is 20)."""
REFUSED = "tbtc/refusedMessage"
"""The notification that stands for a message that was too large to read."""
_PIECE = 1 << 20

log = logging.getLogger("tbtc.lsp")


def refusal(size: int) -> str:
    """What the editor is told about a message of ``size`` bytes that was dropped."""
    return (f"the editor sent a message of {size:,} bytes, and messages of at most "
            f"{size_text(MAX_MESSAGE)} are read; it was dropped (a document that large is not "
            "checked: close it, or split the spec into files that import each other)")


class BoundedInput:
    """``readline()`` and ``read(n)`` of a binary stream, as pygls's reader calls them,
    never holding more than :data:`MAX_MESSAGE` bytes of one message.

    An input that is not LSP (a header line longer than :data:`MAX_HEADER_LINE`) or that
    ends inside a message reads as its end, with :attr:`failure` saying why."""

    def __init__(self, raw: BinaryIO, limit: int = MAX_MESSAGE) -> None:
        self.raw, self.limit = raw, limit
        self.failure: str | None = None

    def readline(self) -> bytes:
        line = self.raw.readline(MAX_HEADER_LINE)
        if len(line) == MAX_HEADER_LINE and not line.endswith(b"\n"):
            return self._fail(f"the input is not the Language Server Protocol: a header line "
                              f"is longer than {size_text(MAX_HEADER_LINE)}")
        return line

    def read(self, n: int) -> bytes:
        if n <= self.limit:
            body = self.raw.read(n)
            return body if len(body) == n else self._fail(
                f"the input ended {len(body):,} bytes into a message of {n:,} bytes")
        log.error("%s", refusal(n))
        left = n
        while left:
            piece = self.raw.read(min(left, _PIECE))
            if not piece:
                return self._fail(f"the input ended {n - left:,} bytes into a message of "
                                  f"{n:,} bytes, more than the {size_text(self.limit)} "
                                  "that are read")
            left -= len(piece)
        return json.dumps({"jsonrpc": "2.0", "method": REFUSED,
                           "params": {"bytes": n}}).encode()

    def _fail(self, why: str) -> bytes:
        self.failure = why
        return b""
