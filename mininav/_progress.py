"""Progress bars on stderr for the long calls (``simulate_batch``, ``tune``, ``sweep``, ``mininav bench``).

Every long call takes ``progress=``: None (the default) draws a bar when stderr is a terminal, True
always draws one, False never does.  The bars are tqdm's, imported on first use (``import mininav``
does not load tqdm); a call with the bar off does not import it at all.
"""

from __future__ import annotations

import sys

from .errors import InvalidArgumentError


def check_progress(progress) -> bool:
    """Whether a call draws its bar: ``progress`` (None: when ``sys.stderr`` is a terminal).

    Raises
    ------
    InvalidArgumentError
        ``progress`` is neither True, False nor None.
    """
    if progress is None:
        isatty = getattr(sys.stderr, "isatty", None)
        try:
            return bool(isatty()) if callable(isatty) else False
        except ValueError:  # a closed stream
            return False
    if progress is True or progress is False:
        return progress
    raise InvalidArgumentError(
        f"progress must be True (draw a bar on stderr), False (none) or None (a bar when stderr is a "
        f"terminal), got {progress!r}"
    )


class NoBar:
    """The bar of a call with ``progress`` off: every method does nothing."""

    total = 0

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def progress_bar(total: int, desc: str, enabled: bool, unit: str = "it"):
    """A tqdm bar on ``sys.stderr`` of ``total`` items, or a bar that does nothing when ``enabled`` is
    False.  ``total`` may be raised later (``bar.total += k``, then ``bar.refresh()``), as
    :func:`mininav.tune` does when each stage of its search starts.

    The bar stays on screen when it closes, unless it is drawn below another one (a call inside a
    call: ``mininav bench --motion`` runs :func:`mininav.tune`), which then keeps the line.
    """
    if not enabled:
        return NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=None, dynamic_ncols=True)
