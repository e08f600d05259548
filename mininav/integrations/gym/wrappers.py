"""A safety shield around any Gymnasium environment: :class:`SafetyFilterWrapper`.

It filters each action through the controller before the inner environment sees it.  A
state-dependent filter needs the observation, which a ``gymnasium.ActionWrapper`` never sees, so
this is a ``gymnasium.Wrapper``: it caches the latest observation, holds the path parameter ``tau``
(reset by :meth:`~SafetyFilterWrapper.reset`) and runs the controller designed for the environment's
period ``dt`` (the rule of :func:`mininav.sim.loop.designed_for`): safety holds between samples under
the environment's zero-order hold.

RL agents and other stochastic policies belong in this sampled loop: in continuous time
(:func:`mininav.simulate`) the adaptive integrator calls the policy many times per step, with time
going backwards.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ...errors import InvalidArgumentError
from ...sim.loop import ClosedLoop
from .shield import (
    _INTERVENED,
    _check_ctrl_and_period,
    _Episode,
    _finite_vector,
    _space_bounds,
    observation_eps,
    outside_tube,
    shielded_controller,
)

__all__ = ["SafetyFilterWrapper"]


class SafetyFilterWrapper(gym.Wrapper):
    """Filter every action of ``env`` through a :class:`~mininav.PathFollowingController`.

    Parameters
    ----------
    env : gymnasium.Env
        Any environment that holds each action for ``dt`` seconds.
    ctrl : PathFollowingController
        With a QP (``solver`` not None).  Built with ``dt=None``, the wrapper
        runs a copy designed for ``dt``; built with ``dt=dt``, itself; another
        period is an error.  Without bounds of its own, it takes those of a
        finite Box action space; when both are given and differ it raises.
    dt : float
        The environment's period [s].
    obs_to_state : callable, optional
        ``obs -> x`` (n,).  Default: the observation is the state.
    action_to_control : callable, optional
        ``action -> u_nom`` (m,).  Default: the action is the input.
    control_to_action : callable, optional
        ``u_safe -> action``.  Default: ``u_safe`` cast to the action space's dtype.

    Notes
    -----
    :meth:`step` returns the inner environment's ``info`` with two keys added:

    ``info["mininav"]``
        Of the state the action was filtered at (the previous observation):
        ``u_nom``, ``u_safe``, ``intervened`` (``u_safe != u_nom``),
        ``correction`` ``|u_safe - u_nom|``, ``V``, ``d``, ``margin`` ``d - V``,
        ``tau`` (at that sample), ``status``, ``fallback`` and ``code`` (the
        fallback's reason code, else None).  Of the state the step returns:
        ``clearance``, the signed distance of its output ``z = h(x)`` to the
        controller's obstacles [m] (negative inside), for a cost of your own
        on the real distance.  On the step that ends an episode also
        ``episode``: ``steps``, ``interventions``, ``fallbacks``,
        ``min_margin``, ``min_clearance``, ``cost``.
    ``info["cost"]``
        Safety-Gymnasium's convention, of the state the step returns: 1.0
        when it is inside an obstacle or outside the tube beyond rounding
        (:func:`outside_tube`: ``V - d`` above the controller's ``rtol`` times
        ``d`` plus the observation's rounding), else 0.0.
    """

    def __init__(self, env, ctrl, dt, obs_to_state=None, action_to_control=None, control_to_action=None):
        super().__init__(env)
        _check_ctrl_and_period(ctrl, dt)
        for label, fn in (
            ("obs_to_state", obs_to_state),
            ("action_to_control", action_to_control),
            ("control_to_action", control_to_action),
        ):
            if fn is not None and not callable(fn):
                raise InvalidArgumentError(f"{label} must be callable or None, got {type(fn).__name__}")
        self.dt = float(dt)
        m = ctrl.system.m
        bounds = _space_bounds(env.action_space, m, action_to_control is not None)
        self.controller = shielded_controller(ctrl, self.dt, bounds)
        self._loop = ClosedLoop(self.controller)
        self._n, self._m = ctrl.system.n, m
        self._obs_to_state = obs_to_state
        self._action_to_control = action_to_control
        self._control_to_action = control_to_action
        self._dtype = getattr(env.action_space, "dtype", None)
        c = self.controller
        self._path, self._evaluate, self._level = c.path, c.certificate.evaluate, c.level
        self._rtol = c.filter.rtol
        self._eps = observation_eps(env.observation_space)
        self._h = c.system.h
        self._distance = c.obstacles.distance
        self._x: np.ndarray | None = None
        self._t = 0.0
        self._episode = _Episode()

    @property
    def tau(self) -> float:
        """The path parameter now."""
        return self._loop.tau

    def _state(self, obs) -> np.ndarray:
        raw = obs if self._obs_to_state is None else self._obs_to_state(obs)
        return _finite_vector(
            raw,
            self._n,
            f"the observation must give a state of shape ({self._n},), got {np.shape(raw)}: give "
            "obs_to_state= to map the observation to the state",
            "the observation gave a non-finite state",
        )

    def reset(self, *, seed=None, options=None):
        """Reset the inner environment and the governor (``tau = 0``, counts cleared)."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._loop.reset()
        self._x = self._state(obs)
        self._t = 0.0
        self._episode = _Episode()
        return obs, info

    def filter_action(self, action):
        """The safe action at the cached state and ``tau``, and its ``info["mininav"]`` (no env step)."""
        if self._x is None:
            raise InvalidArgumentError("call reset() before step(): the shield needs the first observation")
        raw = action if self._action_to_control is None else self._action_to_control(action)
        u_nom = _finite_vector(
            raw,
            self._m,
            f"action must give an input of shape ({self._m},), got {np.shape(raw)}: give "
            "action_to_control= to map the action to the input",
            "action must be finite, got",
        )
        tau = self._loop.tau
        out = self._loop.act(self._t, self._x, u_nom)
        u_safe = out.u
        f = out.filter
        correction = float(np.linalg.norm(u_safe - u_nom))
        info = {
            "u_nom": u_nom,
            "u_safe": u_safe,
            "intervened": correction > _INTERVENED,
            "correction": correction,
            "V": out.V,
            "d": out.d,
            "margin": out.d - out.V,
            "tau": tau,
            "status": f.status if f is not None else "explicit",
            "fallback": bool(f is not None and f.fallback),
            "code": f.code if f is not None else None,
        }
        if self._control_to_action is not None:
            act = self._control_to_action(u_safe)
        elif self._dtype is not None:
            act = u_safe.astype(self._dtype)
        else:
            act = u_safe
        return act, info

    def step(self, action):
        """Filter ``action``, step the inner environment with the safe one, advance ``tau`` by ``dt``."""
        act, mn_info = self.filter_action(action)
        obs, reward, terminated, truncated, info = self.env.step(act)
        self._loop.advance(self.dt)
        self._t += self.dt
        x = self._state(obs)
        self._x = x
        ze = self._path(self._loop.tau)
        V, grad, _ = self._evaluate(x, ze)
        clearance = float(self._distance(self._h(x)))
        outside = outside_tube(V, self._level(x, ze), grad, x, self._rtol, self._eps)
        cost = 1.0 if (clearance < 0.0 or outside) else 0.0
        mn_info["clearance"] = clearance
        self._episode.add(mn_info["intervened"], mn_info["fallback"], mn_info["margin"], clearance, cost)
        if terminated or truncated:
            mn_info["episode"] = self._episode.summary()
        info = dict(info)
        info["mininav"] = mn_info
        info["cost"] = cost
        return obs, reward, terminated, truncated, info
