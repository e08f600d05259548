"""What both shields share: the controller they run, their argument checks, the cost rule, the counts.

:class:`~mininav.integrations.gym.SafetyFilterWrapper` (:mod:`.wrappers`) and its vector twin
:class:`~mininav.integrations.gym.VectorSafetyFilterWrapper` (:mod:`.vector`) build their controller
with :func:`shielded_controller`, count a state as unsafe by :func:`outside_tube` (to the rounding of
:func:`observation_eps`) and sum an episode in the same ``_Episode``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from ...errors import InvalidArgumentError
from ...sim.loop import designed_for

__all__ = ["observation_eps", "outside_tube", "shielded_controller"]


#: |u_safe - u_nom| above this counts as an intervention (the QP returns the nominal bit for bit when
#: it already satisfies the CLF row, so only real changes count).
_INTERVENED = 1e-9


def _controller_bounds(ctrl):
    """The controller's actuator box ``(lb, ub)``, or None."""
    f = ctrl.filter
    if f is not None and f.lb is not None and f.ub is not None:
        return np.asarray(f.lb, dtype=float), np.asarray(f.ub, dtype=float)
    return None


def _space_bounds(space, m: int, mapped: bool):
    """Finite Box bounds of the action space in control units, or None."""
    if mapped or not isinstance(space, spaces.Box):
        return None
    if space.shape != (m,):
        raise InvalidArgumentError(
            f"env.action_space has shape {space.shape}, the controller's input has m = {m}: give "
            f"action_to_control= and control_to_action= to map between them"
        )
    lo, hi = np.asarray(space.low, dtype=float), np.asarray(space.high, dtype=float)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return None
    return lo, hi


def shielded_controller(ctrl, dt: float, space_bounds):
    """The controller a shield of period ``dt`` runs: designed for ``dt``, with the action space's
    bounds when the controller has none (an error when both are given and differ)."""
    if ctrl.filter is None:
        raise InvalidArgumentError(
            "ctrl needs a QP to filter the environment's actions: it was built with solver=None; "
            "give solver= (e.g. 'osqp')"
        )
    designed_for(ctrl, dt)  # a controller designed for another period is an error
    own = _controller_bounds(ctrl)
    if space_bounds is None:
        return designed_for(ctrl, dt)
    if own is not None:
        if not (np.allclose(own[0], space_bounds[0]) and np.allclose(own[1], space_bounds[1])):
            raise InvalidArgumentError(
                f"ctrl has bounds ({own[0].tolist()}, {own[1].tolist()}) but env.action_space has "
                f"({space_bounds[0].tolist()}, {space_bounds[1].tolist()}): give the controller the "
                f"action space's bounds, or none (the wrapper then takes them from the action space)"
            )
        return designed_for(ctrl, dt)
    # A copy with the action space's bounds, designed for dt (one design, not two).
    return ctrl.replace(bounds=(space_bounds[0], space_bounds[1]), dt=dt)


def _finite_vector(raw, size: int, shape_message: str, finite_message: str) -> np.ndarray:
    """``raw`` as a float vector of length ``size``; else an InvalidArgumentError (shape, finiteness)."""
    try:
        v = np.asarray(raw, dtype=float).reshape(size)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(shape_message) from exc
    if not np.all(np.isfinite(v)):
        raise InvalidArgumentError(f"{finite_message} {v}")
    return v


def observation_eps(space) -> float:
    """The relative rounding of the coarsest floating part of an observation space.

    float32's ``eps`` for a float32 ``Box`` (or a ``Dict`` / ``Tuple`` holding one), else float64's.
    """
    eps = float(np.finfo(np.float64).eps)
    if isinstance(space, spaces.Box) and np.issubdtype(space.dtype, np.floating):
        return max(eps, float(np.finfo(space.dtype).eps))
    parts = getattr(space, "spaces", None)  # Dict (a dict) and Tuple (a tuple) spaces
    if parts is not None:
        return max(
            [eps, *(observation_eps(s) for s in (parts.values() if isinstance(parts, dict) else parts))]
        )
    return eps


def outside_tube(V, d, grad, x, rtol: float, eps: float):
    """``V > d`` beyond rounding: the controller's tolerance and the observation's own rounding.

    The tube of Def. 2 is ``V <= d``; the controller holds it to ``rtol``
    relative (its filter's ``rtol``), and a state read from an observation of
    relative precision ``eps`` (float32: 1.2e-7) carries ``|grad V| eps |x|``
    of rounding in ``V``, once in the state the action was filtered at and
    once in the state returned.  So a state counts as outside when
    ``V - d > rtol d + 2 eps |grad V| |x|``.  Scalar (``grad``, ``x`` of shape
    (n,)) or per row (``(N,)`` values, ``(N, n)`` arrays).
    """
    slack = rtol * np.abs(d) + 2.0 * eps * np.linalg.norm(grad, axis=-1) * np.linalg.norm(x, axis=-1)
    return V - d > slack


class _Episode:
    """Running counts of one episode."""

    __slots__ = ("steps", "interventions", "fallbacks", "min_margin", "min_clearance", "cost")

    def __init__(self) -> None:
        self.steps = self.interventions = self.fallbacks = 0
        self.min_margin = self.min_clearance = math.inf
        self.cost = 0.0

    def add(self, intervened: bool, fallback: bool, margin: float, clearance: float, cost: float) -> None:
        self.steps += 1
        self.interventions += intervened
        self.fallbacks += fallback
        self.min_margin = min(self.min_margin, margin)
        self.min_clearance = min(self.min_clearance, clearance)
        self.cost += cost

    def summary(self) -> dict[str, Any]:
        return {
            "steps": self.steps,
            "interventions": self.interventions,
            "fallbacks": self.fallbacks,
            "min_margin": self.min_margin,
            "min_clearance": self.min_clearance,
            "cost": self.cost,
        }


#: The keys of the episode summary, and which of them count (int) rather than measure (float).
_EPISODE_KEYS = ("steps", "interventions", "fallbacks", "min_margin", "min_clearance", "cost")
_EPISODE_COUNTS = ("steps", "interventions", "fallbacks")


def _check_ctrl_and_period(ctrl, dt) -> None:
    """The wrappers' ``ctrl`` (a controller) and ``dt`` (a positive period), each named when wrong."""
    if not hasattr(ctrl, "control") or not hasattr(ctrl, "governor"):
        raise InvalidArgumentError(
            f"ctrl must be a mininav.PathFollowingController, got {type(ctrl).__name__}"
        )
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) or not dt > 0:
        raise InvalidArgumentError(f"dt must be a positive period in s, got {dt!r}")
