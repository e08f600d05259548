"""A run among obstacles that move, judged by the promise made there (Concepts, "A world that moves").

Among obstacles that move the controller promises *passive safety*: the robot
never drives into an obstacle; a contact can only happen while it is at rest
(an obstacle walking into a robot that stands still).  The run is judged
against the truth, the obstacles where they were at each row, not what the
controller saw:

* ``clearance``: a contact (negative clearance) at a row where the robot moved
  (its output faster than :data:`MOVING_SPEED` over the interval before or after
  the row) breaks the promise; a contact at rest does not (``traj.min_clearance``
  still shows it);
* ``obstacle_speed``: an obstacle that moved faster than its declared bound
  between two of the controller's samples (:class:`~mininav.core.moving.ObstacleSensor`)
  broke the promise's assumption, whether or not a contact followed;
* ``tau`` as in every run; the tube is not promised (an obstacle may walk into
  it faster than the robot can leave).
"""

from __future__ import annotations

import numpy as np

from .checks import BrokenPromise, check_promises

__all__ = ["MOVING_SPEED", "moving_clearance", "output_speeds", "passive_promises"]

#: Below this output speed [m/s] the robot counts as at rest (the issue's threshold for a contact).
MOVING_SPEED = 0.05


def moving_clearance(obstacles, t: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """The signed distance of each row's output ``Z[i]`` to the obstacles as they were at ``t[i]``."""
    out = np.empty(len(t))
    for i, (ti, zi) in enumerate(zip(t.tolist(), Z, strict=True)):
        now = obstacles.at(ti)
        out[i] = float(now.distance(zi)) if len(now) else np.inf
    return out


def output_speeds(t: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """Per row, the larger of the output's mean speeds over the intervals before and after it."""
    if len(t) < 2:
        return np.zeros(len(t))
    dt = np.diff(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        seg = np.where(dt > 0.0, np.linalg.norm(np.diff(Z, axis=0), axis=1) / np.where(dt > 0, dt, 1.0), 0.0)
    speed = np.zeros(len(t))
    speed[:-1] = seg
    speed[1:] = np.maximum(speed[1:], seg)
    return speed


def passive_promises(t, Z, V, D, tau, clearance, sensor) -> list[BrokenPromise]:
    """The promises a run among moving obstacles broke (see the module): clearance while moving, tau,
    and the obstacles' declared speed bounds as the controller's sensor saw them."""
    moving = output_speeds(t, Z) > MOVING_SPEED
    judged = np.where(moving, clearance, np.inf)  # a contact at rest is the obstacle's doing
    none = np.zeros(0, dtype=int)
    broken = []
    for b in check_promises(t, V, D, tau, judged, tube_rows=none):
        if b.promise == "clearance":
            b = b._replace(detail=f"{b.detail}, while the robot moved (passive safety)")
        broken.append(b)
    worst = sensor.worst_violation()
    if worst is not None:
        tv, j, i, speed, bound = worst
        what = sensor.parts[j].describe(i)
        broken.append(
            BrokenPromise(
                "obstacle_speed",
                float(tv),
                f"{what} moved at {speed:.3g} m/s over its declared bound {bound:.3g} m/s "
                f"(first seen at the sample t = {min(v[0] for v in sensor.violations):.6g} s); the "
                "guarantee assumes the bounds",
            )
        )
    return broken
