"""Control-affine systems ``xdot = f(x) + g(x) u`` with output ``z = h(x)`` (eq. 2).

Arrays in, arrays out: states are 1-D float64 arrays of length ``n``, inputs of
length ``m`` and outputs of length ``p``.  The shipped systems are the paper's
double integrator (eq. 4), unicycle (eq. 6) and extended unicycle (eq. 28).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .._validation import as_matrix, as_vector, inherits
from ..errors import InvalidArgumentError

_DEFAULT_CERTIFICATES: dict[type, Callable] = {}


def register_default_certificate(system_class: type, factory: Callable) -> None:
    """Make ``factory(system)`` the default certificate of ``system_class`` and its subclasses."""
    _DEFAULT_CERTIFICATES[system_class] = factory


__all__ = ["ControlAffineSystem", "LinearSystem", "DoubleIntegrator", "Unicycle", "ExtendedUnicycle"]

ArrayFn = Callable[[np.ndarray], np.ndarray]


class ControlAffineSystem:
    """A control-affine system ``xdot = f(x) + g(x) u``, ``z = h(x)`` (eq. 2).

    Parameters
    ----------
    f : callable
        Drift, ``f(x) -> (n,)``.
    g : callable
        Input matrix, ``g(x) -> (n, m)``.
    h : callable
        Output of interest, ``h(x) -> (p,)`` (the position that must avoid the
        obstacles).
    n, m, p : int
        State, input and output dimensions.
    name : str, optional
        A label used in summaries.

    Notes
    -----
    The callables are checked once, at a zero state, for shape and finiteness.
    """

    def __init__(
        self,
        f: ArrayFn,
        g: ArrayFn,
        h: ArrayFn,
        n: int,
        m: int,
        p: int,
        *,
        name: str | None = None,
    ) -> None:
        for label, dim in (("n", n), ("m", m), ("p", p)):
            if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
                raise InvalidArgumentError(f"{label} must be a positive integer, got {dim!r}")
        for label, fn in (("f", f), ("g", g), ("h", h)):
            if not callable(fn):
                raise InvalidArgumentError(f"{label} must be callable, got {type(fn).__name__}")
        self.n, self.m, self.p = int(n), int(m), int(p)
        self._f, self._g, self._h = f, g, h
        self.name = name or type(self).__name__
        if type(self) is ControlAffineSystem:
            self._check_callables()

    def _check_callables(self) -> None:
        x = np.zeros(self.n)
        for label, fn, shape in (
            ("f", self._f, (self.n,)),
            ("g", self._g, (self.n, self.m)),
            ("h", self._h, (self.p,)),
        ):
            try:
                out = np.asarray(fn(x), dtype=np.float64)
            except Exception as exc:  # the user's callable failed: say which one
                raise InvalidArgumentError(f"{label}(x) raised {type(exc).__name__}: {exc}") from exc
            if out.shape != shape:
                raise InvalidArgumentError(f"{label}(x) must return shape {shape}, got shape {out.shape}")
            if not np.all(np.isfinite(out)):
                raise InvalidArgumentError(
                    f"{label}(x) must return finite values, got {out.tolist()} at the zero state"
                )

    # --- the model -------------------------------------------------------------
    def f(self, x: np.ndarray) -> np.ndarray:
        """Drift ``f(x)``, shape ``(n,)``."""
        return np.asarray(self._f(x), dtype=np.float64)

    def g(self, x: np.ndarray) -> np.ndarray:
        """Input matrix ``g(x)``, shape ``(n, m)``."""
        return np.asarray(self._g(x), dtype=np.float64)

    def h(self, x: np.ndarray) -> np.ndarray:
        """Output ``z = h(x)``, shape ``(p,)``."""
        return np.asarray(self._h(x), dtype=np.float64)

    def h_batch(self, X: np.ndarray) -> np.ndarray:
        """Outputs of the rows of ``X`` (shape ``(N, n)``), shape ``(N, p)``."""
        return np.array([self.h(x) for x in X]).reshape(len(X), self.p)

    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``xdot = f(x) + g(x) u`` for a checked state and input."""
        x = as_vector("x", x, self.n)
        u = as_vector("u", u, self.m)
        return self.f(x) + self.g(x) @ u

    def lie_derivatives(self, x: np.ndarray, grad: np.ndarray) -> tuple[float, np.ndarray]:
        """``(L_f V, L_g V) = (<grad, f(x)>, grad' g(x))`` for a gradient ``grad``."""
        return float(grad @ self.f(x)), grad @ self.g(x)

    # --- batched: one row per state; the defaults loop the scalar maths ----------
    def f_batch(self, X: np.ndarray) -> np.ndarray:
        """``f`` at the rows of ``X`` (N, n): shape ``(N, n)``."""
        return np.array([self.f(x) for x in X], dtype=np.float64).reshape(len(X), self.n)

    def g_batch(self, X: np.ndarray) -> np.ndarray:
        """``g`` at the rows of ``X`` (N, n): shape ``(N, n, m)``."""
        return np.array([self.g(x) for x in X], dtype=np.float64).reshape(len(X), self.n, self.m)

    def dynamics_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """``f(x) + g(x) u`` for the rows of ``X`` (N, n) and ``U`` (N, m): shape ``(N, n)``."""
        return self.f_batch(X) + np.einsum("knm,km->kn", self.g_batch(X), U)

    def lie_derivatives_batch(self, X: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(L_f V, L_g V)`` at the rows of ``X``, gradients ``G`` (N, n): ``(N,)``, ``(N, m)``."""
        if len(X) == 0:
            return np.zeros(0), np.zeros((0, self.m))
        pairs = [self.lie_derivatives(x, g) for x, g in zip(X, G, strict=True)]
        return np.array([p[0] for p in pairs], dtype=np.float64), np.array(
            [p[1] for p in pairs], dtype=np.float64
        )

    # --- capabilities of the sampled design (dt=): None when the system has none ------
    def hold_speeds(self, X: np.ndarray, u: np.ndarray, delta: float) -> np.ndarray | None:
        """Speeds ``s`` (J+1,) at the states ``X`` (J+1, n) of a held interval, or None (the default).

        ``X`` is the state at the grid offsets ``0, delta, 2 delta, ...`` under the input ``u`` held
        constant.  A system that can bound its output's speed returns ``s`` with
        ``|z'(t)| <= max(s_j, s_{j+1})`` for every ``t`` in ``[t_j, t_{j+1}]``: then the sampled
        design's clearance along the hold is a bound
        (:meth:`~mininav.model.discrete.HoldModel.clearance`).  None: the design uses a
        finite-difference speed times 1.5, a check, not a proof, and warns
        (:class:`~mininav.HoldMarginWarning`).  The design probes it once, at construction, with
        zero arrays: return None there too when the system has no bound.  The kinematic and
        extended unicycles implement it (``|z'| = |v|``); linear plants are bounded from ``A, B, C``.
        """
        return None

    def rest_input(self, x: np.ndarray) -> np.ndarray | None:
        """An input that holds the state still, ``f(x) + g(x) u = 0``, or None where none does.

        The least-squares solution, kept when it zeroes the state's rate to rounding
        (``|f + g u| <= 1e-12 max(1, |f|)``): for the kinematic unicycle ``u = 0`` anywhere (it stops at
        once); for the double integrator and the extended unicycle only where the velocity is already
        zero (they must brake first).  A controller among obstacles that move falls back to it when
        no held input keeps clear of them (passive safety; Concepts, "A world that moves").
        """
        x = np.asarray(x, dtype=float)
        fx = np.asarray(self.f(x), dtype=float)
        gx = np.asarray(self.g(x), dtype=float).reshape(self.n, self.m)
        u, *_ = np.linalg.lstsq(gx, -fx, rcond=None)
        scale = max(1.0, float(np.linalg.norm(fx)))
        if not np.all(np.isfinite(u)) or float(np.linalg.norm(fx + gx @ u)) > 1e-12 * scale:
            return None
        return u

    def braking(self, x: np.ndarray, h: float, lb=None, ub=None):
        """The sampled braking manoeuvre from ``x`` under a hold of ``h`` and the box ``[lb, ub]``, or None.

        ``(u0, outputs, duration)``: the first held input, a polyline ``(M, p)`` of outputs that holds
        every output the manoeuvre passes through until the state is at rest (a rest input exists
        there), and how long it takes [s].  A controller among obstacles that move accepts an input
        only when braking from the next state stays clear of the obstacles' reach, and brakes
        otherwise, so that the robot is at rest whenever it is touched (passive safety; Concepts,
        "A world that moves").  None (the default): no manoeuvre known (a system with a rest input
        everywhere needs none).  The double integrator implements it.
        """
        return None

    def hold_states(self, x: np.ndarray, u: np.ndarray, t: np.ndarray) -> np.ndarray | None:
        """The states ``(len(t), n)`` at the offsets ``t`` from ``x`` under the held ``u``, in closed form.

        None (the default): the sampled design integrates the hold with DOP853
        (:class:`~mininav.model.discrete.HoldModel`).  Non-finite entries mark a failed hold.
        The kinematic unicycle implements it (a held ``(v, w)`` moves it along a circular arc).
        """
        return None

    def hold_states_batch(self, X: np.ndarray, U: np.ndarray, t: np.ndarray) -> np.ndarray | None:
        """:meth:`hold_states` per row: ``(N, len(t), n)`` from the states ``X`` (N, n) under ``U`` (N, m).

        The default calls :meth:`hold_states` row by row; None when it has no closed form.
        """
        out = np.empty((len(X), len(t), self.n))
        for i in range(len(X)):
            S = self.hold_states(X[i], U[i], t)
            if S is None:
                return None
            out[i] = S
        return out

    def hold_speeds_batch(self, S: np.ndarray, U: np.ndarray, delta: float) -> np.ndarray | None:
        """:meth:`hold_speeds` per row of the grid states ``S`` (N, J+1, n): ``(N, J+1)``, or None.

        The default calls :meth:`hold_speeds` row by row; None when it has no bound.
        """
        out = np.empty(S.shape[:2])
        for i in range(len(S)):
            sp = self.hold_speeds(S[i], U[i], delta)
            if sp is None:
                return None
            out[i] = sp
        return out

    def rest_input_batch(self, X: np.ndarray) -> np.ndarray:
        """:meth:`rest_input` per row, ``(N, m)``: NaN rows where no input holds the state still.

        The default calls :meth:`rest_input` row by row.
        """
        out = np.full((len(X), self.m), np.nan)
        for i in range(len(X)):
            u = self.rest_input(X[i])
            if u is not None:
                out[i] = u
        return out

    def default_certificate(self):
        """The system's certified Lyapunov pair (Assumption 2), when one is registered for its class.

        The certificate modules register their factories with
        :func:`register_default_certificate` (certificates import systems, never
        the reverse).
        """
        for cls in type(self).__mro__:
            factory = _DEFAULT_CERTIFICATES.get(cls)
            if factory is not None:
                return factory(self)
        raise InvalidArgumentError(
            f"certificate must be given for {self.name}: it ships no default certificate "
            "(use mininav.QuadraticCertificate.lqr for a linear system, or write a Certificate)"
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, m={self.m}, p={self.p})"


class LinearSystem(ControlAffineSystem):
    """A linear system ``xdot = A x + B u``, ``z = C x``.

    Its default certificate is the LQR one from CARE (eq. 11) with ``Q = I``
    and ``R = r I`` (``r = 1e-3`` unless given).
    """

    def __init__(self, A, B, C, *, R: float | np.ndarray = 1e-3, Q=None, name: str | None = None):
        A = as_matrix("A", A, (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise InvalidArgumentError(f"A must be square, got shape {A.shape}")
        B = as_matrix("B", B, (n, None))
        C = as_matrix("C", C, (None, n))
        self.A, self.B, self.C = A.copy(), B.copy(), C.copy()
        m, p = B.shape[1], C.shape[0]
        self.R = float(np.asarray(R)) * np.eye(m) if np.ndim(R) == 0 else as_matrix("R", R, (m, m))
        self.Q = np.eye(n) if Q is None else as_matrix("Q", Q, (n, n))
        super().__init__(  # bound methods, not lambdas: a linear system pickles (process pools, Dask)
            f=self.f,
            g=self.g,
            h=self.h,
            n=n,
            m=m,
            p=p,
            name=name,
        )

    @classmethod
    def from_statespace(cls, ss, *, R: float | np.ndarray = 1e-3, Q=None, name: str | None = None):
        """The linear system of a python-control ``StateSpace`` (continuous time, ``D = 0``).

        Parameters
        ----------
        ss : control.StateSpace
            ``xdot = A x + B u``, ``y = C x + D u``; ``y`` becomes the output ``z``
            that follows the path.  python-control is needed only to build it.
        R, Q, name
            As for :class:`LinearSystem`.

        Raises
        ------
        InvalidArgumentError
            ``ss`` is not a state-space model, is discrete time (``ss.dt`` not
            0 or None), or has a non-zero ``D`` (the output must not depend on u).
        """
        missing = [k for k in ("A", "B", "C", "D") if not hasattr(ss, k)]
        if missing:
            raise InvalidArgumentError(
                f"ss must be a python-control StateSpace (control.ss(A, B, C, D)), got {type(ss).__name__}"
            )
        dt = getattr(ss, "dt", 0)
        if dt is not None and dt is not True and dt != 0:
            raise InvalidArgumentError(
                f"ss must be continuous time (ss.dt = 0), got ss.dt = {dt!r}: mininav designs for a "
                f"sampling period itself (PathFollowingController(..., dt=h)); give the continuous plant"
            )
        if dt is True:
            raise InvalidArgumentError(
                "ss must be continuous time (ss.dt = 0), got ss.dt = True (discrete, unspecified period)"
            )
        D = np.asarray(ss.D, dtype=float)
        if D.size and np.any(D != 0):
            raise InvalidArgumentError(
                f"ss must have D = 0 (the output z = C x may not depend on u), got D with "
                f"max |D| = {float(np.max(np.abs(D))):g}"
            )
        return cls(np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C), R=R, Q=Q, name=name)

    def f(self, x):
        return self.A @ x

    def g(self, x):
        return self.B

    def h(self, x):
        return self.C @ x

    def h_batch(self, X):
        return np.asarray(X) @ self.C.T

    def lie_derivatives(self, x, grad):
        return float(self.A.dot(x).dot(grad)), grad @ self.B

    def f_batch(self, X):
        if not inherits(self, LinearSystem, "f"):
            return super().f_batch(X)
        return np.asarray(X) @ self.A.T

    def g_batch(self, X):
        if not inherits(self, LinearSystem, "g"):
            return super().g_batch(X)
        return np.broadcast_to(self.B, (len(X), self.n, self.m))

    def dynamics_batch(self, X, U):
        if not inherits(self, LinearSystem, "f", "g"):
            return super().dynamics_batch(X, U)
        return np.asarray(X) @ self.A.T + np.asarray(U) @ self.B.T

    def lie_derivatives_batch(self, X, G):
        if not inherits(self, LinearSystem, "lie_derivatives"):
            return super().lie_derivatives_batch(X, G)
        return np.einsum("ij,ij->i", G, X @ self.A.T), G @ self.B


#: The double integrator's default LQR weights: ``Q = diag(q_p I, q_v I)``, ``R = r I``.  Chosen with
#: :func:`mininav.tune` on the paper's scene and random scenes (docs: "Tune the tube"); the scale (x100
#: of ``Q = diag(1, 1e-3)``, ``R = 7.5e-3``) makes the default ``c = 10`` act as ``c = 1000`` would on
#: the unscaled pair (V and d scale together, so only ``c (d - V)`` sees it).
DOUBLE_INTEGRATOR_WEIGHTS = {"q_p": 100.0, "q_v": 0.1, "r": 0.75}


class DoubleIntegrator(LinearSystem):
    """The double integrator of Example 1 (eq. 4) in ``dim`` dimensions.

    ``x = [p, v]`` (positions then velocities), ``u`` = acceleration,
    ``z = p``.  The default certificate is the LQR (eq. 11) with the tuned weights
    ``Q = diag(100 I, 0.1 I)`` and ``R = 0.75 I`` (:data:`DOUBLE_INTEGRATOR_WEIGHTS`), not the
    paper's ``Q = I``, ``R = 1e-3 I`` (Sec. IV-B), which under ``|u_i| <= 5`` crawls.  The paper's
    pair is ``QuadraticCertificate.lqr(DoubleIntegrator(), Q=np.eye(4), R=1e-3)``, the certificate of
    :func:`mininav.scenarios.paper` (Fig. 2).
    """

    def __init__(self, dim: int = 2, *, R: float | np.ndarray | None = None, Q=None):
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
            raise InvalidArgumentError(f"dim must be a positive integer, got {dim!r}")
        k = int(dim)
        w = DOUBLE_INTEGRATOR_WEIGHTS
        R = w["r"] if R is None else R
        Q = np.diag([w["q_p"]] * k + [w["q_v"]] * k) if Q is None else Q
        eye, zero = np.eye(k), np.zeros((k, k))
        A = np.block([[zero, eye], [zero, zero]])
        B = np.vstack([zero, eye])
        C = np.hstack([eye, zero])
        self.dim = k
        super().__init__(A, B, C, R=R, Q=Q, name=f"DoubleIntegrator({k}D)")

    def f(self, x):
        k = self.dim
        out = np.zeros(2 * k)
        out[:k] = x[k:]
        return out

    def h(self, x):
        return x[: self.dim].copy()

    def h_batch(self, X):
        return np.asarray(X)[:, : self.dim].copy()

    def braking(self, x, h, lb=None, ub=None):
        """Brake along ``-v``: ``a_k = -(v_k / |v_k|) min(a_max, |v_k| / h)`` held each period, ``a_max`` the
        largest deceleration the box allows in every direction (``min_i min(ub_i, -lb_i)``).

        The output moves along the ray of ``v`` only, so the manoeuvre's outputs are the segment from
        ``p`` to ``p + L v / |v|``, ``L`` the exact travel of the held steps (full steps of
        ``|v| h - a_max h^2 / 2``, then ``|v| h / 2`` to rest).  None when the box does not hold 0
        in its interior, or when ``f``/``g`` are overridden.
        """
        if not inherits(self, DoubleIntegrator, "f", "g", "h"):
            return None
        k = self.dim
        x = np.asarray(x, dtype=float)
        p, v = x[:k], x[k:]
        a_max = math.inf
        if lb is not None and ub is not None:
            a_max = float(np.min(np.minimum(np.asarray(ub, float), -np.asarray(lb, float))))
            if not a_max > 0.0:
                return None
        speed = float(np.linalg.norm(v))
        if speed == 0.0:
            return np.zeros(k), p[None, :].copy(), 0.0
        direction = v / speed
        travel, duration, s = 0.0, 0.0, speed
        first = None
        while s > 0.0:
            a = min(a_max, s / h)
            if first is None:
                first = -direction * a
            if a < s / h:  # a full step at a_max
                travel += s * h - 0.5 * a * h * h
                s -= a * h
            else:  # the last step: to rest at its end
                travel += 0.5 * s * h
                s = 0.0
            duration += h
        assert first is not None
        return first, np.vstack([p, p + travel * direction]), duration

    def lie_derivatives(self, x, grad):
        k = self.dim
        # ndarray.dot of the (checked) state, not @: the same product, bit for bit, ~0.25 us less.
        return float(x[k:].dot(grad[:k])), grad[k:].copy()

    def f_batch(self, X):
        if not inherits(self, DoubleIntegrator, "f"):
            return super().f_batch(X)
        k = self.dim
        out = np.zeros((len(X), 2 * k))
        out[:, :k] = X[:, k:]
        return out

    def dynamics_batch(self, X, U):
        if not inherits(self, DoubleIntegrator, "f", "g"):
            return super().dynamics_batch(X, U)
        k = self.dim
        return np.concatenate([X[:, k:], U], axis=1)

    def lie_derivatives_batch(self, X, G):
        if not inherits(self, DoubleIntegrator, "lie_derivatives"):
            return super().lie_derivatives_batch(X, G)
        k = self.dim
        return np.einsum("ij,ij->i", G[:, :k], X[:, k:]), G[:, k:]


class Unicycle(ControlAffineSystem):
    """The kinematic unicycle of Example 2 (eq. 6).

    ``x = [p1, p2, theta]``, ``u = [v, w]`` (speed in [m/s], turn rate in
    [rad/s]), ``z = [p1, p2]``.  The default certificate is the pair (12)/(13)
    as corrected in NOTES E4.
    """

    def __init__(self) -> None:
        super().__init__(f=self.f, g=self.g, h=self.h, n=3, m=2, p=2, name="Unicycle")

    def f(self, x):
        return np.zeros(3)

    def g(self, x):
        c, s = math.cos(x[2]), math.sin(x[2])
        return np.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])

    def h(self, x):
        return np.array([x[0], x[1]])

    def h_batch(self, X):
        return np.asarray(X)[:, :2].copy()

    def lie_derivatives(self, x, grad):
        c, s = math.cos(x[2]), math.sin(x[2])
        return 0.0, np.array([grad[0] * c + grad[1] * s, grad[2]])

    def f_batch(self, X):
        return np.zeros((len(X), 3)) if inherits(self, Unicycle, "f") else super().f_batch(X)

    def g_batch(self, X):
        if not inherits(self, Unicycle, "g"):
            return super().g_batch(X)
        out = np.zeros((len(X), 3, 2))
        out[:, 0, 0], out[:, 1, 0], out[:, 2, 1] = np.cos(X[:, 2]), np.sin(X[:, 2]), 1.0
        return out

    def hold_speeds(self, X, u, delta):
        """``|z'| = |v|``, held over the interval (eq. 6); None when ``f``, ``g`` or ``h`` is overridden."""
        if not inherits(self, Unicycle, "f", "g", "h"):
            return None
        return np.full(len(X), abs(float(u[0])))

    def hold_states(self, x, u, t):
        """The held interval exactly: ``theta = theta_k + w t`` and ``p = p_k + v t [sinc-like terms]``.

        Eq. (6) with ``u`` constant; None when ``f`` or ``g`` is overridden.
        """
        if not inherits(self, Unicycle, "f", "g"):
            return None
        v, w = float(u[0]), float(u[1])
        th = x[2] + w * t
        wt = w * t
        # (sin(th) - sin(th0)) / w = t [cos(th0) S(wt) - sin(th0) C(wt)], with S = sin(a)/a,
        # C = (1 - cos a)/a; their series near a = 0 keep the arc exact as w -> 0.
        small = np.abs(wt) < 1e-4
        safe = np.where(small, 1.0, wt)
        a2 = wt * wt
        S = np.where(small, 1.0 - a2 / 6.0, np.sin(safe) / safe)
        C = np.where(small, wt / 2.0 - wt * a2 / 24.0, (1.0 - np.cos(safe)) / safe)
        c0, s0 = math.cos(x[2]), math.sin(x[2])
        out = np.empty((len(t), 3))
        out[:, 0] = x[0] + v * t * (c0 * S - s0 * C)
        out[:, 1] = x[1] + v * t * (s0 * S + c0 * C)
        out[:, 2] = th
        return out

    def hold_states_batch(self, X, U, t):
        """:meth:`hold_states` per row (eq. 6 under a held input), the same arithmetic over
        ``(N, len(t))`` at once."""
        if not inherits(self, Unicycle, "f", "g", "hold_states"):
            return super().hold_states_batch(X, U, t)
        X, U, t = np.asarray(X, dtype=float), np.asarray(U, dtype=float), np.asarray(t, dtype=float)
        v, w = U[:, :1], U[:, 1:2]
        wt = w * t  # (N, len(t))
        small = np.abs(wt) < 1e-4
        safe = np.where(small, 1.0, wt)
        a2 = wt * wt
        S = np.where(small, 1.0 - a2 / 6.0, np.sin(safe) / safe)
        C = np.where(small, wt / 2.0 - wt * a2 / 24.0, (1.0 - np.cos(safe)) / safe)
        c0, s0 = np.cos(X[:, 2:3]), np.sin(X[:, 2:3])
        out = np.empty((len(X), len(t), 3))
        out[..., 0] = X[:, :1] + v * t * (c0 * S - s0 * C)
        out[..., 1] = X[:, 1:2] + v * t * (s0 * S + c0 * C)
        out[..., 2] = X[:, 2:3] + wt
        return out

    def hold_speeds_batch(self, S, U, delta):
        """:meth:`hold_speeds` per row: ``|v|`` at every grid state of the row."""
        if not inherits(self, Unicycle, "f", "g", "h", "hold_speeds"):
            return super().hold_speeds_batch(S, U, delta)
        return np.broadcast_to(np.abs(np.asarray(U, dtype=float)[:, :1]), S.shape[:2]).copy()

    def rest_input_batch(self, X):
        """``u = 0`` holds the kinematic unicycle still anywhere (``f = 0``); the default when overridden."""
        if not inherits(self, Unicycle, "f", "g", "rest_input"):
            return super().rest_input_batch(X)
        return np.zeros((len(X), 2))

    def lie_derivatives_batch(self, X, G):
        if not inherits(self, Unicycle, "lie_derivatives"):
            return super().lie_derivatives_batch(X, G)
        c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
        return np.zeros(X.shape[0]), np.stack([G[:, 0] * c + G[:, 1] * s, G[:, 2]], axis=1)


class ExtendedUnicycle(ControlAffineSystem):
    """The dynamic extension of the unicycle (eq. 28).

    ``x = [p1, p2, theta, v, w]``, ``u = [a, q]`` (linear acceleration in
    [m/s^2], angular acceleration in [rad/s^2]), ``z = [p1, p2]``.  The
    default certificate is the certified backstepping law of NOTES E5.
    """

    def __init__(self) -> None:
        super().__init__(f=self.f, g=self.g, h=self.h, n=5, m=2, p=2, name="ExtendedUnicycle")

    def f(self, x):
        th, v = x[2], x[3]
        return np.array([v * math.cos(th), v * math.sin(th), x[4], 0.0, 0.0])

    def g(self, x):
        out = np.zeros((5, 2))
        out[3, 0] = out[4, 1] = 1.0
        return out

    def h(self, x):
        return np.array([x[0], x[1]])

    def h_batch(self, X):
        return np.asarray(X)[:, :2].copy()

    def lie_derivatives(self, x, grad):
        th, v = x[2], x[3]
        lf = v * (grad[0] * math.cos(th) + grad[1] * math.sin(th)) + grad[2] * x[4]
        return lf, np.array([grad[3], grad[4]])

    def f_batch(self, X):
        if not inherits(self, ExtendedUnicycle, "f"):
            return super().f_batch(X)
        th, v = X[:, 2], X[:, 3]
        out = np.zeros((len(X), 5))
        out[:, 0], out[:, 1], out[:, 2] = v * np.cos(th), v * np.sin(th), X[:, 4]
        return out

    def g_batch(self, X):
        if not inherits(self, ExtendedUnicycle, "g"):
            return super().g_batch(X)
        out = np.zeros((len(X), 5, 2))
        out[:, 3, 0] = out[:, 4, 1] = 1.0
        return out

    def hold_speeds(self, X, u, delta):
        """``|z'| = |v|``, affine in ``t`` under a held ``a`` (so convex): the end speeds bound each step.

        None when ``f``, ``g`` or ``h`` is overridden.
        """
        if not inherits(self, ExtendedUnicycle, "f", "g", "h"):
            return None
        return np.abs(X[:, 3])

    def lie_derivatives_batch(self, X, G):
        if not inherits(self, ExtendedUnicycle, "lie_derivatives"):
            return super().lie_derivatives_batch(X, G)
        th, v = X[:, 2], X[:, 3]
        lf = v * (G[:, 0] * np.cos(th) + G[:, 1] * np.sin(th)) + G[:, 2] * X[:, 4]
        return lf, G[:, 3:5].copy()
