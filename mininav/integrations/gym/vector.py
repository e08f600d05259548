"""The shield of :mod:`.wrappers` around a Gymnasium vector environment: one batched step for all rows.

As Gymnasium keeps ``wrappers/<name>.py`` beside ``wrappers/vector/<name>.py``, this twin answers row
by row as :class:`~mininav.integrations.gym.SafetyFilterWrapper` does, with the helpers of
:mod:`.shield`, and filters the live rows at once with
:meth:`~mininav.PathFollowingController.step_batch`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ...errors import InvalidArgumentError
from .shield import (
    _EPISODE_COUNTS,
    _EPISODE_KEYS,
    _INTERVENED,
    _check_ctrl_and_period,
    _Episode,
    _finite_vector,
    _space_bounds,
    observation_eps,
    outside_tube,
    shielded_controller,
)

__all__ = ["VectorSafetyFilterWrapper"]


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
        N = len(X)
        Ze = c.path(self._Tau)  # (N, p); the clamped ends are the path's own end points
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
