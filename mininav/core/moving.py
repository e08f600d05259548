"""Obstacles that move, as a sampled controller sees them: their positions at its samples, their speed bounds.

A controller designed for the period ``h`` (``dt=h``) whose obstacle set moves
(:class:`~mininav.MovingCircles`, alone or in a union with static obstacles)
never reads the obstacles' future.  At each sample ``t_k`` its
:class:`ObstacleSensor` reads the positions at ``t_k`` and builds, from the
declared speed bounds ``vbar``, the discs each obstacle can reach:

* ``O_k = swept(t_k, h)`` (radius ``r + vbar h``: every point a disc can reach
  during the hold ``[t_k, t_k + h]``) for the safe level, the filter and the
  check of the held interval;
* ``O_k+ = swept(t_k, 2h)`` for the discrete governor's test at the next sample:
  every disc of ``O_{k+1}`` lies inside ``O_k+`` (its centre moves by at most
  ``vbar h``), so ``d(O_k+) <= d(O_{k+1})``, and a reference the governor accepts
  at ``t_k`` is still in the tube at ``t_{k+1}``, whatever the obstacles did.

The stages read the current set through one :class:`LiveObstacles`, which the
sensor points at ``O_k`` or ``O_k+``.  The sensor also compares the positions
it sees from one sample to the next with the declared bounds: an obstacle
faster than its bound is warned about (a :class:`~mininav.MininavWarning`
naming it and its measured speed) and recorded (``violations``), so that a run
whose assumption broke says so (Concepts, "A world that moves").
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import InvalidArgumentError, MininavWarning
from ..geometry import Obstacles

__all__ = ["LiveObstacles", "ObstacleSensor", "static_part"]

#: A measured speed counts as over its bound beyond this relative slack (and 1e-9 m/s): rounding.
SPEED_RTOL = 1e-9


def static_part(obstacles: Obstacles) -> Obstacles | None:
    """The part of ``obstacles`` that does not move (None when every part moves)."""
    if not getattr(obstacles, "moving", False):
        return obstacles
    parts = getattr(obstacles, "parts", None)
    if parts is None:
        return None
    still = [p for p in parts if not getattr(p, "moving", False)]
    if not still:
        return None
    out = still[0]
    for p in still[1:]:
        out = out | p
    return out


def moving_parts(obstacles: Obstacles) -> list:
    """The parts of ``obstacles`` that move, in order."""
    parts = getattr(obstacles, "parts", None)
    if parts is None:
        return [obstacles] if getattr(obstacles, "moving", False) else []
    return [p for p in parts if getattr(p, "moving", False)]


class LiveObstacles(Obstacles):
    """The static set the stages see at the current sample: a view that :class:`ObstacleSensor` repoints.

    Every query goes to the set it points at (:meth:`point`).
    """

    def __init__(self, current: Obstacles, dim: int | None = None) -> None:
        self.current = current
        self.dim = current.dim if dim is None else int(dim)

    def point(self, current: Obstacles) -> None:
        """Show ``current`` (a static set of the same dimension) from now on."""
        self.current = current

    def distance(self, z):
        return self.current.distance(z)

    def __len__(self) -> int:
        return len(self.current)

    def describe(self, index: int) -> str:
        return self.current.describe(index)

    def boundary_samples(self, points_per_unit: int):
        return self.current.boundary_samples(points_per_unit)

    def quadratic_minimum(self, S):
        return self.current.quadratic_minimum(S)

    def exact_distance(self, z):
        return self.current.exact_distance(z)

    def __repr__(self) -> str:
        return f"LiveObstacles({self.current!r})"


class ObstacleSensor:
    """What a controller designed for the period ``h`` sees of a moving obstacle set (see the module).

    Parameters
    ----------
    obstacles : Obstacles
        A set with ``moving`` True (``at``, ``swept``; its moving parts have ``centers_at`` and
        ``max_speed``).
    h : float
        The controller's period [s].
    """

    def __init__(self, obstacles: Obstacles, h: float) -> None:
        if not getattr(obstacles, "moving", False):
            raise InvalidArgumentError("ObstacleSensor needs an obstacle set that moves (obstacles.moving)")
        self.obstacles = obstacles
        self.h = float(h)
        self.parts = moving_parts(obstacles)
        still = static_part(obstacles)
        #: The view every stage of the controller reads.
        self.live = LiveObstacles(obstacles.at(0.0) if still is None else still, obstacles.dim)
        #: ``(t, part, index, measured speed, bound)`` of every sample pair where an obstacle broke its bound.
        self.violations: list[tuple[float, int, int, float, float]] = []
        self._last: tuple[float, list[np.ndarray]] | None = None  # the last sample: (t, positions)
        self._warned: set[tuple[int, int]] = set()

    def reset(self) -> None:
        """Forget the positions seen (a new run)."""
        self._last = None
        self.violations = []
        self._warned = set()

    def observe(self, t: float) -> None:
        """The sample at ``t``: read the positions, check the speeds since the last sample, show ``O_k``
        (the discs swept over one hold)."""
        t = float(t)
        if self._last is not None and self._last[0] == t:  # the same sample again: nothing new to read
            self.live.point(self.obstacles.swept(t, self.h))
            return
        now = [np.asarray(p.centers_at(t), dtype=float) for p in self.parts]
        if self._last is not None and t > self._last[0]:
            t0, before = self._last
            for j, (p, c0, c1) in enumerate(zip(self.parts, before, now, strict=True)):
                speed = np.linalg.norm(c1 - c0, axis=1) / (t - t0)
                vbar = np.broadcast_to(np.asarray(p.max_speed, dtype=float), speed.shape)
                over = np.flatnonzero(speed > vbar * (1.0 + SPEED_RTOL) + 1e-9)
                for i in over.tolist():
                    self.violations.append((t, j, i, float(speed[i]), float(vbar[i])))
                    if (j, i) not in self._warned:
                        self._warned.add((j, i))
                        warnings.warn(
                            f"{p.describe(i)} moved at {speed[i]:.3g} m/s between the samples at "
                            f"t = {t0:.6g} s and {t:.6g} s, over its declared bound {vbar[i]:.3g} m/s: the "
                            "controller's guarantee assumes the bound (Concepts, 'A world that moves')",
                            MininavWarning,
                            stacklevel=4,
                        )
        self._last = (t, now)
        self.live.point(self.obstacles.swept(t, self.h))

    def reach(self, horizon: float) -> Obstacles:
        """Every point an obstacle can occupy within ``horizon`` seconds of the last sample."""
        if self._last is None:
            raise InvalidArgumentError("ObstacleSensor needs a sample first: call observe(t)")
        return self.obstacles.swept(self._last[0], float(horizon))

    def widen(self) -> None:
        """Show ``O_k+ = swept(t_k, 2h)``: what the governor's test at the next sample may use."""
        self.live.point(self.reach(2.0 * self.h))

    def show(self, t: float, horizon: float) -> None:
        """Show ``swept(t, horizon)`` without reading a sample (what a run's tube is judged against)."""
        self.live.point(self.obstacles.swept(float(t), float(horizon)))

    def worst_violation(self) -> tuple[float, int, int, float, float] | None:
        """The violation with the largest excess over its bound (the earliest of equals), or None."""
        if not self.violations:
            return None
        return max(self.violations, key=lambda v: (v[3] - v[4], -v[0]))

    def __repr__(self) -> str:
        n, v = len(self.parts), len(self.violations)
        return f"ObstacleSensor(h={self.h:g}, moving parts={n}, violations={v})"
