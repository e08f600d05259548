"""One thread-safe guard on ``sys.stdout``, for the solvers that print from inside a solve.

osqp 1.1 prints "Polishing not needed" to ``sys.stdout`` even with
``verbose=False`` (upstream: osqp/osqp#785, an unguarded ``c_print`` in
``polish.c``).  Swapping ``sys.stdout`` for a sink around each solve is not
thread-safe: two threads that save and restore it interleave, and the process
is left writing into the sink.  So instead a :class:`StdoutGuard` is installed
*once*, on the first muted solve (``import mininav`` changes nothing): a proxy
in ``sys.stdout`` that forwards every write to the real stream, unless the
writing thread is inside :func:`muted` or :func:`call_muted` (a set
of thread ids).  No solve rebinds ``sys.stdout``; other threads' output is never
swallowed.

If the user (or a test harness: pytest's ``capsys``, ``contextlib.redirect_stdout``)
later replaces ``sys.stdout`` with a stream of their own, nothing breaks: the
next muted solve wraps *that* stream in a guard of its own, once, under a lock
(the guard forwards every attribute, so ``getvalue()``, ``fileno()``, ``encoding``
... still work), and when the user restores their old stream the old guard
is simply back.  Only writes made by a thread inside a muted call are dropped.
When ``sys.stdout`` is None (no console) the guard does nothing.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

__all__ = ["StdoutGuard", "install", "muted", "call_muted"]

_T = TypeVar("_T")
_get_ident = threading.get_ident
_lock = threading.Lock()
#: The threads inside a muted call (by ``threading.get_ident()``); adding and discarding are atomic.
_MUTED: set[int] = set()


class StdoutGuard:
    """A proxy for a text stream that drops the writes of the threads inside :func:`muted`.

    Everything else (``flush``, ``fileno``, ``encoding``, ``getvalue``, ...) is
    forwarded to the wrapped stream, :attr:`stream`.
    """

    def __init__(self, stream) -> None:
        object.__setattr__(self, "stream", stream)

    def write(self, s):
        if _MUTED and _get_ident() in _MUTED:
            return len(s)
        return self.stream.write(s)

    def writelines(self, lines):
        if _MUTED and _get_ident() in _MUTED:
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


def call_muted(fn: Callable[[], _T]) -> _T:
    """``fn()`` with this thread's writes to ``sys.stdout`` dropped: the backends' hot path (~0.2 us).

    If the user replaced ``sys.stdout`` since the guard was installed, their stream is guarded too.
    """
    if type(sys.stdout) is not StdoutGuard:
        install()
    tid = _get_ident()
    if tid in _MUTED:  # nested: the outer call unmutes
        return fn()
    _MUTED.add(tid)
    try:
        return fn()
    finally:
        _MUTED.discard(tid)


@contextmanager
def muted() -> Iterator[None]:
    """``with muted():`` drops this thread's writes to ``sys.stdout`` (nestable; other threads unaffected)."""
    if type(sys.stdout) is not StdoutGuard:
        install()
    tid = _get_ident()
    if tid in _MUTED:
        yield
        return
    _MUTED.add(tid)
    try:
        yield
    finally:
        _MUTED.discard(tid)
