"""Gymnasium integration: a safety shield around any environment (``pip install 'mininav[gym]'``).

:class:`SafetyFilterWrapper` filters each action through the controller
before the inner environment sees it.  A state-dependent filter needs the
observation, which a ``gymnasium.ActionWrapper`` never sees, so this is a
``gymnasium.Wrapper``: it caches the latest observation, holds the path
parameter ``tau`` (reset by :meth:`~SafetyFilterWrapper.reset`) and runs the
controller designed for the environment's period ``dt`` (the rule of
:func:`mininav.sim.loop.designed_for`): safety holds between samples under
the environment's zero-order hold.

RL agents and other stochastic policies belong in this sampled loop: in
continuous time (:func:`mininav.simulate`) the adaptive integrator calls the
policy many times per step, with time going backwards.

Importing this module registers :class:`PathFollowingEnv` as
``"mininav/PathFollowing-v0"``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..._validation import positive
from ...errors import InvalidArgumentError
from ...sim.loop import ClosedLoop, designed_for

__all__ = [
    "MAP_SCENES",
    "PathFollowingEnv",
    "SafetyFilterWrapper",
    "VectorSafetyFilterWrapper",
    "map_scenario",
]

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


class VectorSafetyFilterWrapper(gym.vector.VectorWrapper):
    """Filter every sub-environment's action of a Gymnasium vector environment, in one batched step.

    Each step filters the live sub-environments' actions at once with
    :meth:`~mininav.PathFollowingController.step_batch` (the given actions
    replace the nominal, so its shared time ``t`` reaches nothing), and
    advances each ``tau`` by ``dt``; row by row the answers are those of
    :class:`SafetyFilterWrapper` at the same state, ``tau`` and action (exactly,
    to rounding, with the closed form; to the solver's tolerance with an
    iterative backend, warm-started from another row).  The controller is
    the one designed for ``dt``; ``infos["mininav"]["vectorized"]`` says
    whether ``step_batch`` ran every stage as array expressions (see its
    notes for what loops per row).  Sub-environments that Gymnasium's next-step
    autoreset resets at this step (their previous step ended an episode)
    get their action through unfiltered, as the vector environment ignores
    it, count no intervention and no cost; their governor resets.

    ``infos["mininav"]`` holds one entry per sub-environment, each of the
    state that :class:`SafetyFilterWrapper`'s key describes: ``u_nom``,
    ``u_safe`` (num_envs, m); ``intervened``, ``correction``, ``V``, ``d``,
    ``margin``, ``tau``, ``fallback``, ``reset`` (num_envs,) of the state
    filtered at; ``clearance`` (num_envs,) of the state returned (on a reset
    row, the new episode's first state); ``status`` (num_envs,) of str
    (``"reset"`` for the masked rows) and ``code`` (num_envs,) of object (the
    fallback's reason code, else None); and ``vectorized`` (bool).  On a step
    that ends an episode of some sub-environment it also holds ``episode``,
    a dict of (num_envs,) arrays (``steps``, ``interventions``,
    ``fallbacks``, ``min_margin``, ``min_clearance``, ``cost``) valid where
    ``_episode`` (num_envs,) is True, Gymnasium's convention for vector
    infos.  ``infos["cost"]`` is (num_envs,), of the states returned, by the
    rule of :class:`SafetyFilterWrapper`.  Parameters as for
    :class:`SafetyFilterWrapper`; ``obs_to_state``, ``action_to_control`` and
    ``control_to_action`` map one sub-environment's observation, action and input.
    """

    def __init__(self, env, ctrl, dt, obs_to_state=None, action_to_control=None, control_to_action=None):
        super().__init__(env)
        _check_ctrl_and_period(ctrl, dt)
        mode = env.metadata.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
        if str(getattr(mode, "value", mode)) != "NextStep":
            raise InvalidArgumentError(
                f"the vector environment's autoreset mode must be NEXT_STEP, got {mode!r}"
            )
        self.dt = float(dt)
        m = ctrl.system.m
        bounds = _space_bounds(env.single_action_space, m, action_to_control is not None)
        self.controller = shielded_controller(ctrl, self.dt, bounds)
        self._n, self._m = ctrl.system.n, m
        self._obs_to_state = obs_to_state
        self._action_to_control = action_to_control
        self._control_to_action = control_to_action
        self._dtype = env.single_action_space.dtype
        N = self.num_envs
        self._X = np.zeros((N, self._n))
        self._T = np.zeros(N)
        self._Tau = np.zeros(N)
        self._autoreset = np.zeros(N, dtype=bool)
        self._episodes = [_Episode() for _ in range(N)]
        self._ready = False
        c = self.controller
        self._rtol = c.filter.rtol
        self._eps = observation_eps(env.single_observation_space)
        self._level_batch = getattr(c.level, "batch", None)

    @property
    def tau(self) -> np.ndarray:
        """The path parameters now, one per sub-environment (a copy)."""
        return self._Tau.copy()

    def _state(self, obs_i, i: int) -> np.ndarray:
        raw = obs_i if self._obs_to_state is None else self._obs_to_state(obs_i)
        return _finite_vector(
            raw,
            self._n,
            f"the observation of sub-environment {i} must give a state of shape ({self._n},), got "
            f"{np.shape(raw)}: give obs_to_state= to map the observation to the state",
            f"the observation of sub-environment {i} gave a non-finite state",
        )

    def _cache(self, obs) -> None:
        N, n = self.num_envs, self._n
        if self._obs_to_state is None and isinstance(obs, np.ndarray) and obs.shape == (N, n):
            X = np.asarray(obs, dtype=float)
            finite = np.all(np.isfinite(X), axis=1)
            if finite.all():
                self._X[:] = X
                return
        for i in range(N):  # a mapped observation, or one to name in the error
            self._X[i] = self._state(obs[i], i)

    def _cost(self) -> tuple[np.ndarray, np.ndarray]:
        """``(cost, clearance)`` per row at the cached states and tau: 1.0 inside an obstacle or outside
        the tube beyond rounding (:func:`outside_tube`), and the signed distance of ``h(x)``."""
        c, X = self.controller, self._X
        from ...control_batch import reference_batch

        N = len(X)
        Ze = reference_batch(c.path, self._Tau)
        V, Grad, _ = c.certificate.evaluate_batch(X, Ze)
        V = np.asarray(V, dtype=float).reshape(N)
        Grad = np.asarray(Grad, dtype=float).reshape(N, self._n)
        if self._level_batch is not None:
            D = np.asarray(self._level_batch(X, Ze), dtype=float).reshape(N)
        else:
            D = np.array([c.level(x, ze) for x, ze in zip(X, Ze, strict=True)], dtype=float)
        clearance = np.asarray(c.obstacles.distance(c.system.h_batch(X)), dtype=float).reshape(N)
        outside = outside_tube(V, D, Grad, X, self._rtol, self._eps)
        return np.where((clearance < 0.0) | outside, 1.0, 0.0), clearance

    def reset(self, *, seed=None, options=None):
        """Reset every sub-environment and its governor."""
        obs, infos = self.env.reset(seed=seed, options=options)
        self._cache(obs)
        self._T[:] = 0.0
        self._Tau[:] = 0.0
        self._autoreset[:] = False
        self._episodes = [_Episode() for _ in range(self.num_envs)]
        self._ready = True
        return obs, infos

    def _inputs(self, actions) -> np.ndarray:
        N, m = self.num_envs, self._m
        if self._action_to_control is None:
            try:
                shape: Any = np.shape(actions)
            except ValueError:  # ragged rows
                shape = "ragged rows"
            if shape != (N, m):
                raise InvalidArgumentError(
                    f"actions must have shape ({N}, {m}), one input of m = {m} per sub-environment "
                    f"(num_envs = {N}), got {shape}: give action_to_control= to map each action"
                )
        else:
            rows = len(actions) if hasattr(actions, "__len__") else None
            if rows != N:
                raise InvalidArgumentError(
                    f"actions must have {N} entries, one per sub-environment (num_envs = {N}), got "
                    f"{'no sequence' if rows is None else rows}"
                )
        if self._action_to_control is None and isinstance(actions, np.ndarray):
            U = np.array(actions, dtype=float)
            if np.all(np.isfinite(U[~self._autoreset])):
                return U
        U = np.zeros((N, m))
        for i in range(N):
            raw = actions[i] if self._action_to_control is None else self._action_to_control(actions[i])
            if self._autoreset[i]:  # ignored by the vector environment: no check, no filter
                v = np.asarray(raw, dtype=float).reshape(-1)
                U[i] = v if v.size == m else np.nan
                continue
            U[i] = _finite_vector(
                raw,
                m,
                f"the action of sub-environment {i} must give an input of shape ({m},), got "
                f"{np.shape(raw)}: give action_to_control= to map the action to the input",
                f"the action of sub-environment {i} must be finite, got",
            )
        return U

    def step(self, actions):
        """Filter the live sub-environments' actions in one batched step, step them all, advance ``tau``."""
        if not self._ready:
            raise InvalidArgumentError("call reset() before step(): the shield needs the first observation")
        N = self.num_envs
        U_nom = self._inputs(actions)
        reset_now = self._autoreset.copy()
        live = np.flatnonzero(~reset_now)
        U_safe = U_nom.copy()
        V, d = np.full(N, np.nan), np.full(N, np.nan)
        tau = np.where(reset_now, 0.0, self._Tau)
        fallback = np.zeros(N, dtype=bool)
        status = np.full(N, "reset", dtype="<U9")
        code = np.full(N, None, dtype=object)
        Td = np.zeros(N)
        vectorized = True
        out_actions = np.array(actions, copy=True)
        if live.size:
            U, Td_live, bi = self.controller.step_batch(
                float(self._T[live].max()), self._X[live], self._Tau[live], U_nom[live]
            )
            U_safe[live], Td[live] = U, Td_live
            V[live], d[live] = bi.V, bi.d
            fallback[live], status[live], code[live] = bi.fallback, bi.status, bi.code
            vectorized = bool(bi.vectorized)
        if self._control_to_action is None:  # the reset rows keep their own (ignored) action
            out_actions = U_safe.astype(self._dtype)
        else:
            for i in live:
                out_actions[i] = np.asarray(self._control_to_action(U_safe[i])).astype(self._dtype)
        obs, rewards, terminations, truncations, infos = self.env.step(out_actions)
        # tau after the hold, per row: Governor.advance (an array period takes its array branch)
        held = self.controller.governor.advance(self._Tau, Td, np.asarray(self.dt))
        self._Tau = np.where(reset_now, 0.0, held)
        self._T = np.where(reset_now, 0.0, self._T + self.dt)
        self._cache(obs)
        cost, clearance = self._cost()
        cost[reset_now] = 0.0
        correction = np.linalg.norm(U_safe - U_nom, axis=1)
        correction[reset_now] = 0.0
        intervened = correction > _INTERVENED
        margin = d - V
        ended = np.logical_or(terminations, truncations) & ~reset_now
        for i in range(N):
            if reset_now[i]:
                self._episodes[i] = _Episode()
            else:
                self._episodes[i].add(
                    bool(intervened[i]),
                    bool(fallback[i]),
                    float(margin[i]),
                    float(clearance[i]),
                    float(cost[i]),
                )
        infos = dict(infos)
        mn_info: dict[str, Any] = {
            "u_nom": U_nom,
            "u_safe": U_safe,
            "intervened": intervened,
            "correction": correction,
            "V": V,
            "d": d,
            "margin": margin,
            "tau": tau,
            "status": status,
            "fallback": fallback,
            "code": code,
            "clearance": clearance,
            "reset": reset_now,
            "vectorized": vectorized,
        }
        if ended.any():
            episode = {k: np.zeros(N, dtype=int if k in _EPISODE_COUNTS else float) for k in _EPISODE_KEYS}
            for i in np.flatnonzero(ended):
                for k, v in self._episodes[i].summary().items():
                    episode[k][i] = v
            mn_info["episode"], mn_info["_episode"] = episode, ended
        infos["mininav"] = mn_info
        infos["cost"] = cost
        self._autoreset = np.logical_or(terminations, truncations)
        return obs, rewards, terminations, truncations, infos


#: The generated maps of :mod:`mininav.geometry.worlds` that ``PathFollowingEnv`` takes by name.
MAP_SCENES = ("warehouse", "office")


def map_scenario(scene: str, start=None, goal=None, clearance: float = 0.25, t_final: float = 60.0):
    """The double integrator's :class:`~mininav.scenarios.Scenario` on a map, along a planned path.

    ``scene`` is ``"warehouse"`` (:func:`mininav.geometry.worlds.warehouse`,
    polygons), ``"office"`` (:func:`mininav.geometry.worlds.office`, an
    occupancy grid) or ``"map:<file.yaml>"``, a ROS map_server map
    (:meth:`mininav.OccupancyGrid.from_ros`, unknown cells occupied).  The
    path is :func:`mininav.plan_path` from ``start`` to ``goal`` (the world's
    own by default; a map file needs both) keeping ``clearance``; the robot
    starts at rest at ``start``.
    """
    from ...geometry import Obstacles, OccupancyGrid, plan_path, worlds
    from ...model.systems import DoubleIntegrator
    from ...scenarios import Scenario

    obstacles: Obstacles
    if scene.startswith("map:"):
        yaml_path = scene[4:]
        if start is None or goal is None:
            raise InvalidArgumentError(
                f"scene {scene!r} is a map file: give start= and goal= (the map has no task of its own)"
            )
        obstacles, name = OccupancyGrid.from_ros(yaml_path), yaml_path
    else:
        world = worlds.warehouse() if scene == "warehouse" else worlds.office()
        obstacles, name = world.obstacles, world.name
        start = world.start if start is None else start
        goal = world.goal if goal is None else goal
    path = plan_path(obstacles, start, goal, clearance)
    x0 = np.r_[path.start, 0.0, 0.0]
    return Scenario(name, DoubleIntegrator(), path, obstacles, x0, float(t_final))


class PathFollowingEnv(gym.Env):
    """A double integrator among obstacles, held for ``dt`` seconds per action (exact ZOH).

    Observation: the state ``[p1, p2, v1, v2]`` (float64).  Action: the
    acceleration, float32 in ``[-a_max, a_max]^2``.  Reward: minus the
    distance to the goal times ``dt``; an episode terminates on a collision
    (checked between samples too) or at the goal (within ``goal_tolerance``),
    and is truncated after ``t_final`` seconds.

    Parameters
    ----------
    scene : str
        ``"paper"``: the paper's scene (eq. 21 path, 13 circles);
        ``"random"``: a seeded random one (:func:`mininav.scenarios.random_scene`,
        seeded by ``reset(seed=)``); ``"warehouse"`` or ``"office"``: a
        generated map (:mod:`mininav.geometry.worlds`) along a path planned
        by :func:`mininav.plan_path`; ``"map:<file.yaml>"``: a ROS map_server
        map file, with ``start`` and ``goal`` (see :func:`map_scenario`).
    dt : float
        Period [s].
    t_final : float
        Episode length [s].
    a_max : float
        Acceleration bound [m/s^2].
    goal_tolerance : float
        Distance to the goal that ends an episode [m].
    start, goal : array (2,), optional
        The task on a map scene (default: the world's own; required for a map file).
    clearance : float
        The clearance the planned path of a map scene keeps [m].
    render_mode : None
        No rendering.

    Attributes
    ----------
    scenario : Scenario
        The current scene: build the shield's controller from its system, path and obstacles.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scene="paper",
        dt=0.05,
        t_final=60.0,
        a_max=10.0,
        goal_tolerance=0.05,
        render_mode=None,
        *,
        start=None,
        goal=None,
        clearance=0.25,
    ):
        from ...scenarios import paper, random_scene

        is_map = isinstance(scene, str) and (scene in MAP_SCENES or scene.startswith("map:"))
        if not (is_map or scene in ("paper", "random")):
            raise InvalidArgumentError(
                f"scene must be 'paper', 'random', {', '.join(map(repr, MAP_SCENES))} or "
                f"'map:<file.yaml>', got {scene!r}"
            )
        if not is_map and (start is not None or goal is not None):
            raise InvalidArgumentError(
                f"start= and goal= set the task of a map scene; scene {scene!r} has its own"
            )
        if render_mode is not None:
            raise InvalidArgumentError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self._paper, self._random = paper, random_scene
        self.scene = scene
        self.dt, self.t_final = positive("dt", dt), positive("t_final", t_final)
        self.goal_tolerance = positive("goal_tolerance", goal_tolerance)
        a = positive("a_max", a_max)
        self.render_mode = render_mode
        if is_map:
            self.scenario = map_scenario(scene, start, goal, clearance, t_final)
        else:
            self.scenario = paper("double_integrator")
        self.action_space = spaces.Box(-a, a, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)
        from scipy.linalg import expm

        A = np.zeros((4, 4))
        A[0, 2] = A[1, 3] = 1.0
        B = np.zeros((4, 2))
        B[2, 0] = B[3, 1] = 1.0
        self._sub = 5
        M = np.zeros((6, 6))
        M[:4, :4], M[:4, 4:] = A, B
        E = expm(M * self.dt / self._sub)
        self._Ad, self._Bd = E[:4, :4], E[:4, 4:]
        self._x = self.scenario.x0.copy()
        self._t = 0.0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self.scene == "random":
            self.scenario = self._random(int(self.np_random.integers(2**31)), "double_integrator")
        self._x = np.asarray(self.scenario.x0, dtype=float).copy()
        self._t = 0.0
        return self._x.copy(), self._info()

    def _info(self):
        p = self._x[:2]
        return {
            "clearance": float(self.scenario.obstacles.distance(p)),
            "distance_to_goal": float(np.linalg.norm(p - self.scenario.path.endpoint)),
        }

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=float).reshape(2), self.action_space.low, self.action_space.high)
        clearance = math.inf
        for _ in range(self._sub):
            self._x = self._Ad @ self._x + self._Bd @ u
            clearance = min(clearance, float(self.scenario.obstacles.distance(self._x[:2])))
        self._t += self.dt
        info = self._info()
        info["clearance"] = clearance
        collided = clearance < 0.0
        reached = info["distance_to_goal"] < self.goal_tolerance
        reward = -info["distance_to_goal"] * self.dt
        truncated = self._t >= self.t_final - 1e-9 and not (collided or reached)
        return self._x.copy(), float(reward), bool(collided or reached), bool(truncated), info


def _register() -> None:
    if "mininav/PathFollowing-v0" not in gym.registry:
        gym.register(id="mininav/PathFollowing-v0", entry_point="mininav.integrations.gym:PathFollowingEnv")


_register()
