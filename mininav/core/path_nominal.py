"""Nominal controllers shipped for users who have none: a path follower built on the certificate.

:class:`PathNominal` is the certificate's explicit law ``u_ze(x)`` (Assumption 2) aimed at a
*carrot*: the path's point a lookahead ahead of the robot's projection onto the path (pure
pursuit).  It ignores the obstacles; wrap it in a :class:`~mininav.PathFollowingController`
with a QP (``solver="osqp"``, ...) and the filter of Remark 5 keeps it in the safe tube.
:class:`PurePursuit` steers the kinematic unicycle toward the same carrot at its top speed, and
:class:`VelocityPursuit` the double integrator at the speed the rest of the path allows.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_float_array, in_range, positive, real
from ..errors import InvalidArgumentError
from ..filter.qp import parse_bounds
from ..geometry import Path

__all__ = ["PathNominal", "PurePursuit", "VelocityPursuit"]


class PathNominal:
    """The explicit law aimed ahead along the path: ``nu(t, x) = u_ze(x)`` with ``ze`` the carrot.

    With ``z = h(x)`` the robot's output, ``s_p = argmin_t |s(t) - z|`` its projection onto the
    path (:meth:`mininav.Path.project`) and ``L`` the lookahead, the carrot is
    ``ze = s(min(s_p + L, T))`` (Def. 1: the path ends at ``s*``), and the nominal is the
    certificate's law toward it, ``u_ze(x)`` of Assumption 2: for the double integrator's LQR pair
    ``u = K (x - [ze, 0])`` (Example 3), a PD toward the carrot; for the unicycles their laws
    (13) and (E5).  Near the end the carrot is ``s*`` itself, so the robot converges to ``s*``
    under the law's own guarantee.

    It is a nominal: it ignores the obstacles and ``tau``.  It takes one state, ``nu(t, x)`` with
    ``x`` (n,) returning (m,), or N states, ``nu(t, X)`` with ``X`` (N, n) returning (N, m), so it
    serves :meth:`~mininav.PathFollowingController.step_batch` and
    :func:`~mininav.simulate_batch` with ``nominal_batched=True``.

    Parameters
    ----------
    system : ControlAffineSystem
        The system; its output ``z = h(x)`` lives where the path does.
    path : Path
        The path to follow.
    certificate : Certificate, optional
        Whose explicit law to aim; None: the system's default certified pair.
    lookahead : float
        ``L`` [output units, m], > 0 (default 1.0).  Larger: faster along straight stretches,
        wider cuts at the corners.
    bounds : (lb, ub), optional
        Actuator limits: each a number or an array of length m.  The output is saturated to the
        box componentwise (``np.clip``).  None (default): not saturated.

    Raises
    ------
    InvalidArgumentError
        A bad argument; the message names it.
    """

    def __init__(self, system, path, certificate=None, *, lookahead: float = 1.0, bounds=None) -> None:
        if not hasattr(system, "lie_derivatives") or not hasattr(system, "h_batch"):
            raise InvalidArgumentError(
                f"system must be a mininav.ControlAffineSystem, got {type(system).__name__}"
            )
        if not isinstance(path, Path):
            raise InvalidArgumentError(f"path must be a mininav.Path, got {type(path).__name__}")
        if path.dim != system.p:
            raise InvalidArgumentError(
                f"path lives in R^{path.dim}, but the system's output z is in R^{system.p}"
            )
        cert = system.default_certificate() if certificate is None else certificate
        if not callable(getattr(cert, "evaluate", None)):
            raise InvalidArgumentError(
                f"certificate must be a mininav.Certificate or None, got {type(certificate).__name__}"
            )
        if cert.system is not None and cert.system.n != system.n:
            raise InvalidArgumentError(
                f"certificate is for a system with n={cert.system.n}, got system with n={system.n}"
            )
        self.system = system
        self.path = path
        self.certificate = cert
        #: The lookahead ``L`` [m].
        self.lookahead = positive("lookahead", lookahead)
        #: The box ``(lb, ub)`` the output is saturated to, or None.
        self.bounds = None if bounds is None else parse_bounds(bounds, system.m)

    def carrot(self, z):
        """The carrot ``s(min(s_p(z) + L, T))`` for one output (p,) or N outputs (N, p)."""
        return self.path(self.path.project(z) + self.lookahead)

    def __call__(self, t, x):
        """``u_ze(x)`` toward the carrot: ``x`` (n,) gives (m,), ``X`` (N, n) gives (N, m), row by row."""
        X = as_float_array("x", x)
        n = self.system.n
        if X.ndim == 1 and X.shape[0] == n:
            ze = self.carrot(self.system.h(X))
            u = np.asarray(self.certificate.evaluate(X, ze)[2], dtype=float)
        elif X.ndim == 2 and X.shape[1] == n:
            Ze = self.carrot(self.system.h_batch(X)).reshape(len(X), self.path.dim)
            u = np.asarray(self.certificate.evaluate_batch(X, Ze)[2], dtype=float)
        else:
            raise InvalidArgumentError(f"x must have shape ({n},) or (N, {n}), got shape {X.shape}")
        if self.bounds is not None:
            u = np.clip(u, *self.bounds)
        return u

    def __repr__(self) -> str:
        return (
            f"PathNominal({type(self.system).__name__}, lookahead={self.lookahead:g}, "
            f"bounds={'None' if self.bounds is None else 'box'})"
        )


class PurePursuit:
    """Pure pursuit for the kinematic unicycle: full speed toward the carrot, slowing near the end.

    With ``z`` the robot's position, ``ze`` the carrot of :class:`PathNominal` (the path's point a
    lookahead ``L`` ahead of the robot's projection, ``s*`` near the end), ``e = ze - z`` and
    ``phi`` the carrot's bearing from the heading (wrapped to ``[-pi, pi)``)::

        v = min(speed, speed_gain |e|) max(cos phi, 0)
        w = clip(turn_gain phi, -turn_rate, turn_rate)

    The speed falls linearly with the distance to the carrot, so the robot reaches ``s*``
    exponentially, where the law (13), cubic in the error, crawls the last tenths of a metre (on a
    straight 10 m path, filtered at a 10 Hz hold: 5.2 s to within 0.1 m of the end, against 6.6 s
    for :class:`PathNominal`).  It is a nominal: it ignores the obstacles and ``tau``, and the
    filter of Remark 5 keeps it in the safe tube.  Like :class:`PathNominal` it takes one state
    ``x`` (3,) or N states ``X`` (N, 3).

    Parameters
    ----------
    system : Unicycle
        The kinematic unicycle (eq. 6).
    path : Path
        The path to follow, in the plane.
    lookahead : float
        ``L`` [m], > 0 (default 0.6).
    speed, turn_rate : float
        The top speed [m/s] and turn rate [rad/s], > 0 (default 2 and 4: the BARN Jackal's).
    speed_gain : float, optional
        [1/s], > 0; default ``2 speed / L``, so that the robot runs at full speed while the carrot
        is more than half a lookahead away.
    turn_gain : float
        [1/s], > 0 (default 4).

    Raises
    ------
    InvalidArgumentError
        A bad argument; the message names it.
    """

    def __init__(
        self,
        system,
        path,
        *,
        lookahead: float = 0.6,
        speed: float = 2.0,
        turn_rate: float = 4.0,
        speed_gain: float | None = None,
        turn_gain: float = 4.0,
    ) -> None:
        from ..model.systems import Unicycle

        if not isinstance(system, Unicycle):
            raise InvalidArgumentError(
                f"system must be a mininav.Unicycle (pure pursuit steers the kinematic unicycle), "
                f"got {type(system).__name__}"
            )
        self._carrot = PathNominal(system, path, lookahead=lookahead)
        self.system = system
        self.path = path
        #: The lookahead ``L`` [m].
        self.lookahead = self._carrot.lookahead
        #: The top speed [m/s] and turn rate [rad/s].
        self.speed = positive("speed", speed)
        self.turn_rate = positive("turn_rate", turn_rate)
        #: The speed's gain on the carrot's distance [1/s].
        self.speed_gain = (
            2.0 * self.speed / self.lookahead if speed_gain is None else positive("speed_gain", speed_gain)
        )
        #: The turn rate's gain on the carrot's bearing [1/s].
        self.turn_gain = positive("turn_gain", turn_gain)

    @classmethod
    def from_bounds(cls, system, path, bounds, **kwargs) -> PurePursuit:
        """Pure pursuit within an input box ``bounds = (lb, ub)``: ``speed = ub[0]`` and
        ``turn_rate = min(ub[1], -lb[1])`` (the other keywords as for the class)."""
        lb, ub = parse_bounds(bounds, 2)
        return cls(system, path, speed=float(ub[0]), turn_rate=float(min(ub[1], -lb[1])), **kwargs)

    def carrot(self, z):
        """The carrot for one output (2,) or N outputs (N, 2) (:meth:`PathNominal.carrot`)."""
        return self._carrot.carrot(z)

    def __call__(self, t, x):
        """``[v, w]`` toward the carrot: ``x`` (3,) gives (2,), ``X`` (N, 3) gives (N, 2), row by row."""
        X = as_float_array("x", x)
        if X.ndim == 1 and X.shape[0] == 3:  # one state: scalar maths, the 10 Hz loop's case
            ze = self.carrot(X[:2])
            e1, e2 = float(ze[0] - X[0]), float(ze[1] - X[1])
            dist = math.hypot(e1, e2)
            if dist == 0.0:  # at the carrot: no bearing, stand still
                return np.zeros(2)
            phi = (math.atan2(e2, e1) - float(X[2]) + math.pi) % (2.0 * math.pi) - math.pi
            v = min(self.speed, self.speed_gain * dist) * max(math.cos(phi), 0.0)
            w = min(max(self.turn_gain * phi, -self.turn_rate), self.turn_rate)
            return np.array([v, w])
        if not (X.ndim == 2 and X.shape[1] == 3):
            raise InvalidArgumentError(f"x must have shape (3,) or (N, 3), got shape {X.shape}")
        return self.steer(X, self.carrot(X[:, :2]).reshape(-1, 2))

    def steer(self, X: np.ndarray, carrots: np.ndarray) -> np.ndarray:
        """The law toward given carrots, row by row: ``X`` (N, 3), ``carrots`` (N, 2) -> (N, 2).

        What :meth:`__call__` does after finding the carrots (robots on paths of their own find theirs
        with :class:`~mininav.geometry.path.PathStack`)."""
        e = carrots - X[:, :2]
        dist = np.hypot(e[:, 0], e[:, 1])
        phi = np.remainder(np.arctan2(e[:, 1], e[:, 0]) - X[:, 2] + np.pi, 2.0 * np.pi) - np.pi
        v = np.minimum(self.speed, self.speed_gain * dist) * np.maximum(np.cos(phi), 0.0)
        w = np.clip(self.turn_gain * phi, -self.turn_rate, self.turn_rate)
        w = np.where(dist > 0.0, w, 0.0)  # at the carrot: no bearing, stand still
        return np.column_stack([v, w])

    def __repr__(self) -> str:
        return (
            f"PurePursuit(lookahead={self.lookahead:g}, speed={self.speed:g}, turn_rate={self.turn_rate:g})"
        )


class VelocityPursuit:
    """Velocity pursuit for the double integrator: toward the carrot at the speed the rest of the
    path allows, the velocity tracked by the acceleration.

    With ``z`` the position, ``z'`` the velocity, ``s_p`` the projection onto the path, ``ze`` the
    carrot of :class:`PathNominal` (the path's point a lookahead ``L`` ahead of ``s_p``; ``s*``
    near the end), ``e = ze - z`` and ``r`` the distance left (the arc length ``T - s_p``, or
    ``|e|`` once the carrot is ``s*``)::

        speed_ref = min(speed, sqrt(2 braking r), gain r / 2)
        u = clip(gain (speed_ref e / |e| - z'), bounds)

    ``sqrt(2 braking r)`` is the speed from which a deceleration of ``braking`` stops in ``r``:
    the robot brakes to the end of the path instead of overshooting it, as the certificate's
    linear law does from speed.  ``gain r / 2`` takes over in the last metres, so that the robot
    settles on ``s*`` exponentially (the cascade's damping ratio is 0.71) rather than circling it
    in the square root's limit cycle.  On the eight scenes of ``mininav bench --motion``, filtered
    (``solver="osqp"``, the system's default certificate, ``c = 1000``, ``|u_i| <= 5``, a 5 ms
    hold) it arrives in 0.62-0.77 of the time of the CLF-CBF-QP baseline under the same limits,
    where :class:`PathNominal` with a tuned pair takes 0.64-0.89.

    It is a nominal: it ignores the obstacles and ``tau``, and the filter of Remark 5 keeps it in
    the safe tube.  Like :class:`PathNominal` it takes one state ``x`` (2p,) or N states ``X``
    (N, 2p).

    Parameters
    ----------
    system : DoubleIntegrator
        ``x = [z, z']``, ``u = z''`` (eq. 4), in any dimension.
    path : Path
        The path to follow, in the system's output space.
    braking : float
        The deceleration planned for [m/s^2], > 0 (:meth:`from_bounds`: 0.7 of the box's).
    lookahead : float
        ``L`` [m], > 0 (default 1.0).
    speed : float
        The top speed [m/s], > 0 (default ``inf``: the braking profile and the filter's tube
        bound it).
    gain : float
        The velocity loop's gain [1/s], > 0 (default 10).
    bounds : (lb, ub), optional
        The output is clipped to this box; None (default): not clipped.

    Raises
    ------
    InvalidArgumentError
        A bad argument; the message names it.
    """

    def __init__(
        self,
        system,
        path,
        *,
        braking: float,
        lookahead: float = 1.0,
        speed: float = math.inf,
        gain: float = 10.0,
        bounds=None,
    ) -> None:
        from ..model.systems import DoubleIntegrator

        if not isinstance(system, DoubleIntegrator):
            raise InvalidArgumentError(
                "system must be a mininav.DoubleIntegrator (velocity pursuit commands the "
                f"acceleration of x = [z, z']), got {type(system).__name__}"
            )
        self._carrot = PathNominal(system, path, lookahead=lookahead, bounds=bounds)
        self.system = system
        self.path = path
        #: The lookahead ``L`` [m].
        self.lookahead = self._carrot.lookahead
        #: The deceleration planned for [m/s^2].
        self.braking = positive("braking", braking)
        top = real("speed", speed)
        if not top > 0.0:
            raise InvalidArgumentError(f"speed must be a number > 0 (inf allowed), got {speed!r}")
        #: The top speed [m/s].
        self.speed = top
        #: The velocity loop's gain [1/s].
        self.gain = positive("gain", gain)
        #: The box ``(lb, ub)`` the output is clipped to, or None.
        self.bounds = self._carrot.bounds

    @classmethod
    def from_bounds(cls, system, path, bounds, *, fraction: float = 0.7, **kwargs) -> VelocityPursuit:
        """Velocity pursuit within an input box ``bounds = (lb, ub)``: clipped to it, and planning to
        brake at ``fraction`` (in ``(0, 1]``, default 0.7) of the deceleration it allows in every
        direction, ``min_i min(ub_i, -lb_i)``, so that some of the box is left for steering."""
        lb, ub = parse_bounds(bounds, system.m)
        share = in_range("fraction", fraction, 0.0, 1.0)
        room = float(min(np.min(ub), np.min(-lb)))
        if not room > 0.0:
            raise InvalidArgumentError(
                "bounds must contain 0 strictly inside (lb < 0 < ub) to brake in every direction, "
                f"got {bounds!r}"
            )
        return cls(system, path, braking=share * room, bounds=(lb, ub), **kwargs)

    def carrot(self, z):
        """The carrot for one output (p,) or N outputs (N, p) (:meth:`PathNominal.carrot`)."""
        return self._carrot.carrot(z)

    def __call__(self, t, x):
        """The acceleration: ``x`` (2p,) gives (p,), ``X`` (N, 2p) gives (N, p), row by row."""
        X = as_float_array("x", x)
        n = self.system.n
        if X.ndim == 1 and X.shape[0] == n:
            return self._rows(X[None])[0]
        if X.ndim == 2 and X.shape[1] == n:
            return self._rows(X)
        raise InvalidArgumentError(f"x must have shape ({n},) or (N, {n}), got shape {X.shape}")

    def _rows(self, X: np.ndarray) -> np.ndarray:
        k, path = self.system.dim, self.path
        Z, vel = X[:, :k], X[:, k:]
        sp = np.atleast_1d(path.project(Z))
        ahead = sp + self.lookahead
        e = np.asarray(path(np.minimum(ahead, path.length)), dtype=float).reshape(len(X), k) - Z
        dist = np.sqrt(np.einsum("ij,ij->i", e, e))
        left = np.where(ahead < path.length, path.length - sp, dist)
        speed = np.minimum(np.minimum(self.speed, np.sqrt(2.0 * self.braking * left)), 0.5 * self.gain * left)
        with np.errstate(invalid="ignore", divide="ignore"):
            toward = np.where((dist > 0.0)[:, None], e / dist[:, None], 0.0)  # at the carrot: stop
        u = self.gain * (speed[:, None] * toward - vel)
        if self.bounds is not None:
            u = np.clip(u, *self.bounds)
        return u

    def __repr__(self) -> str:
        return (
            f"VelocityPursuit(lookahead={self.lookahead:g}, braking={self.braking:g}, speed={self.speed:g}, "
            f"gain={self.gain:g})"
        )
