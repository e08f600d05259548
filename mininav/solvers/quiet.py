"""One thread-safe guard on ``sys.stdout``, for the solvers that print from inside a solve.

osqp 1.1 prints "Polishing not needed" to ``sys.stdout`` even with
``verbose=False``.  Swapping ``sys.stdout`` for a sink around each solve is not
thread-safe: two threads that save and restore it interleave, and the process
is left writing into the sink.  So instead a :class:`StdoutGuard` is installed
*once*, when a backend that needs it is imported (``import mininav`` imports
them): a proxy in ``sys.stdout`` that forwards every write to the real stream,
unless the writing thread is inside :data:`muted` (a thread-local depth).  No
solve rebinds ``sys.stdout``; other threads' output is never swallowed.

If the user (or a test harness: pytest's ``capsys``, ``contextlib.redirect_stdout``)
later replaces ``sys.stdout`` with a stream of their own, nothing breaks: the
next muted solve wraps *that* stream in a guard of its own, once, under a lock
(the guard forwards every attribute, so ``getvalue()``, ``fileno()``, ``encoding``
... still work), and when the user restores their old stream the old guard
is simply back.  Only writes made by a thread inside :data:`muted` are dropped.
When ``sys.stdout`` is None (no console) the guard does nothing.
"""

from __future__ import annotations

import sys
import threading

__all__ = ["StdoutGuard", "install", "muted"]

_local = threading.local()
_lock = threading.Lock()


def _depth() -> int:
    return getattr(_local, "depth", 0)


class StdoutGuard:
    """A proxy for a text stream that drops the writes of the threads inside :data:`muted`.

    Everything else (``flush``, ``fileno``, ``encoding``, ``getvalue``, ...) is
    forwarded to the wrapped stream, :attr:`stream`.
    """

    def __init__(self, stream) -> None:
        object.__setattr__(self, "stream", stream)

    def write(self, s):
        if getattr(_local, "depth", 0):
            return len(s)
        return self.stream.write(s)

    def writelines(self, lines):
        if getattr(_local, "depth", 0):
            return None
        return self.stream.writelines(lines)

    def __getattr__(self, name):
        return getattr(self.stream, name)

    def __setattr__(self, name, value) -> None:
        setattr(self.stream, name, value)

    def __repr__(self) -> str:
        return f"<mininav StdoutGuard around {self.stream!r}>"


def install() -> None:
    """Put a :class:`StdoutGuard` around the current ``sys.stdout`` (once; nothing if it already is one)."""
    out = sys.stdout
    if out is None or type(out) is StdoutGuard:
        return
    with _lock:
        out = sys.stdout
        if out is not None and type(out) is not StdoutGuard:
            sys.stdout = StdoutGuard(out)


class _Muted:
    """``with muted:`` drops this thread's writes to ``sys.stdout`` (nestable; other threads unaffected)."""

    __slots__ = ()

    def __enter__(self):
        if type(sys.stdout) is not StdoutGuard:  # the user replaced sys.stdout since: guard theirs too
            install()
        _local.depth = getattr(_local, "depth", 0) + 1
        return self

    def __exit__(self, *exc) -> None:
        _local.depth -= 1


#: The context manager of the backends: ``with muted: solver.solve()``.
muted = _Muted()
