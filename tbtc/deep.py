"""Run a recursive walk of a deep spec on a thread with a large stack.

Every walk of the IR and of the syntax tree is a recursive function of the node,
one Python frame (or a few) per level.  A spec nests as deep as its text does
(``not not … p``, a 10⁵-term ``and`` chain is a 10⁵-deep binary tree) and deeper
through macros, far past Python's default limit of 1000 frames and past what
the main thread's 8 MiB C stack holds.  Rewriting every backend iteratively is
a larger change than the limit warrants, so the deep cases run here instead: on
one worker thread whose stack is reserved large (address space only: the pages a
walk does not touch cost nothing) with the recursion limit raised while it runs.

The cyclic garbage collector is paused while a call runs there (:func:`paused_gc`):
a deep spec's walks allocate by the hundred thousand beside a heap of acyclic nodes
as large, and the collector's full passes over that heap were over half of the
first fast evaluation of a 10⁵-term chain (6.3 s, 2.9 s without them), freeing
nothing; reference counting frees as usual.

Ordinary specs never pay for the thread: the entry points call :func:`deep_if`
with the depth of what they walk (``ir.Node.depth`` is O(1)), and only a depth
over :data:`SHALLOW` moves the work to the thread.  The depth a spec may have
at all is bounded by the checker (:mod:`tbtc.limits`), so :data:`RECURSION_LIMIT`
frames always suffice.

>>> call_deep(sum, [1, 2, 3])
6
"""
from __future__ import annotations

import contextlib
import functools
import gc
import queue
import sys
import threading
from typing import Callable, Iterator, TypeVar

__all__ = ["call_deep", "deep", "deep_if", "in_deep_thread", "paused_gc", "SHALLOW",
           "RECURSION_LIMIT"]

T = TypeVar("T")

SHALLOW = 100
"""Up to this depth a walk runs where it is called (a few frames per level fit in 1000)."""

RECURSION_LIMIT = 2_000_000
"""Frames allowed on the deep thread: the checker's depth limit times a few frames a level."""

STACK_BYTES = 1 << 30
"""The deep thread's stack: ~ 2 KiB of C stack per frame at the deepest nesting allowed."""

SMALLER_STACKS = (1 << 28, 1 << 26)
"""Stacks tried when the address space is capped below :data:`STACK_BYTES` (``ulimit -v``),
each with a recursion limit of one frame per 2 KiB: a spec nested deeper then ends in
"spec too large" (a RecursionError), never in a crash."""

_state = threading.local()
_lock = threading.Lock()
_jobs: "queue.SimpleQueue[tuple[Callable, tuple, dict, dict, threading.Event]]" = queue.SimpleQueue()
_worker: threading.Thread | None = None
_running = 0              # calls in progress; the recursion limit is raised while any is
_saved_limit = 0
_frames = RECURSION_LIMIT  # the limit the deep thread's stack holds


def _raise_limit() -> None:
    global _running, _saved_limit
    with _lock:
        if _running == 0:
            _saved_limit = sys.getrecursionlimit()
            sys.setrecursionlimit(max(_saved_limit, _frames))
        _running += 1


def _restore_limit() -> None:
    global _running
    with _lock:
        _running -= 1
        if _running == 0:
            sys.setrecursionlimit(_saved_limit)


def in_deep_thread() -> bool:
    """Whether the caller already runs on the deep thread (calls then run directly)."""
    return getattr(_state, "deep", False)


def _serve() -> None:
    _state.deep = True
    while True:
        fn, args, kwargs, box, done = _jobs.get()
        try:
            with paused_gc():    # a deep spec is a big heap of acyclic nodes: each pass of the
                box["value"] = fn(*args, **kwargs)   # collector walked it, freeing nothing
        except BaseException as err:      # noqa: BLE001 - handed to the caller as is
            box["error"] = err
        finally:
            done.set()


def _start() -> None:
    global _worker, _frames
    with _lock:
        if _worker is not None and _worker.is_alive():
            return
        for stack in (STACK_BYTES, *SMALLER_STACKS):
            old = threading.stack_size(stack)     # process-wide: set only around the start
            try:
                worker = threading.Thread(target=_serve, name="tbtc-deep", daemon=True)
                worker.start()
            except RuntimeError:                  # "can't start new thread": no address space
                continue
            finally:
                threading.stack_size(old)
            _worker = worker
            _frames = RECURSION_LIMIT if stack == STACK_BYTES else stack // 2048
            return
        raise MemoryError("cannot reserve a stack for the deep-walk thread")


def call_deep(fn: Callable[..., T], *args, **kwargs) -> T:
    """``fn(*args, **kwargs)`` on the deep thread; its exception is re-raised here.

    One thread, started on first use and kept (a thread per call would cost ~0.1 ms
    and a stack reservation each time); callers from several threads take turns.
    Re-entrant: from the deep thread itself the call runs directly.  The thread is a
    daemon and the caller waits interruptibly, so Ctrl-C still ends a command line
    tool.  The recursion limit is per interpreter: it is raised only while a call
    runs (a thread with an ordinary stack could not use it: it would crash where it
    now gets a RecursionError).
    """
    if in_deep_thread():
        return fn(*args, **kwargs)
    _start()
    box: dict[str, object] = {}
    done = threading.Event()
    _raise_limit()
    try:
        _jobs.put((fn, args, kwargs, box, done))
        done.wait()
    finally:
        _restore_limit()
    if "error" in box:
        err = box["error"]
        raise err.with_traceback(err.__traceback__)  # type: ignore[union-attr]
    return box["value"]  # type: ignore[return-value]


def deep_if(depth: int, fn: Callable[..., T], *args, **kwargs) -> T:
    """``fn(*args, **kwargs)``, on the deep thread when ``depth`` exceeds :data:`SHALLOW`."""
    if depth > SHALLOW and not in_deep_thread():
        return call_deep(fn, *args, **kwargs)
    return fn(*args, **kwargs)


def deep(fn: Callable[..., T]) -> Callable[..., T]:
    """Decorator: the function always runs on the deep thread (for walks of unknown depth)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        return call_deep(fn, *args, **kwargs)
    return wrapper


@contextlib.contextmanager
def paused_gc(pause: bool = True) -> Iterator[None]:
    """The cyclic garbage collector paused inside the block when ``pause`` (and it runs).

    For code that builds acyclic trees by the million (parsing, elaborating a big spec):
    the collector's passes over the young nodes cost a quarter to a half of that time
    and would free nothing.  Reference counting still frees everything as usual.
    """
    pause = pause and gc.isenabled()
    if pause:
        gc.disable()
    try:
        yield
    finally:
        if pause:
            gc.enable()
