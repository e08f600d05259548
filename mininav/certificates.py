"""Certified Lyapunov pairs (Assumption 2) and their projections ``eta`` (eqs. 25, 29).

A certificate gives, for a reference output ``z_e``:

* ``V_ze(x)`` and its analytic gradient;
* the explicit law ``u_ze(x)`` with ``<grad V, f(x, u_ze(x))> <= -alpha3(V)`` (eq. 8);
* the decay ``alpha3`` (a K-infinity function of V);
* the projection ``eta_ze(q) = min V_ze`` over the states whose output is
  ``q`` (eqs. 25, 27, 29), from which the safe level ``d`` is built.

Shipped: :class:`QuadraticCertificate` (LQR from CARE, eq. 11),
:class:`UnicycleCertificate` (eqs. 12-14 as corrected in NOTES E4) and
:class:`ExtendedUnicycleCertificate` (Sec. IV-C, NOTES E5).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ._validation import as_matrix, positive, positive_definite
from .errors import InfeasibleError, InvalidArgumentError

__all__ = [
    "Certificate",
    "QuadraticCertificate",
    "UnicycleCertificate",
    "ExtendedUnicycleCertificate",
    "unicycle_radial_level",
]


class Certificate:
    """Interface of a Lyapunov pair per Assumption 2.

    Subclasses implement :meth:`evaluate` and :meth:`eta`; the safe level uses
    :meth:`radial_level` or :attr:`quadratic_form` when they are available
    (exact ``d``) and :meth:`eta` with :meth:`eta_lipschitz` otherwise
    (boundary sampling, eqs. 23, 26, 30).

    Attributes
    ----------
    system : ControlAffineSystem
        The system the pair certifies.
    certified : bool
        True when (8) holds for the explicit law; only certified pairs may
        serve the QP filter.
    quadratic_form : ndarray or None
        ``S`` when ``eta_ze(q) = (q - ze)' S (q - ze)`` exactly.
    """

    system = None
    certified: bool = True
    quadratic_form: np.ndarray | None = None

    def evaluate(self, x: np.ndarray, ze: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Return ``(V_ze(x), grad_x V_ze(x), u_ze(x))`` in one pass."""
        raise NotImplementedError

    def _checked(self, x, ze) -> tuple[np.ndarray, np.ndarray]:
        """``x`` and ``ze`` as finite vectors of the certified system's sizes."""
        from ._validation import as_vector

        sys_ = self.system
        return (
            as_vector("x", x, None if sys_ is None else sys_.n),
            as_vector("ze", ze, None if sys_ is None else sys_.p),
        )

    def value(self, x, ze) -> float:
        """``V_ze(x)`` (Assumption 2)."""
        return self.evaluate(*self._checked(x, ze))[0]

    def gradient(self, x, ze) -> np.ndarray:
        """``grad_x V_ze(x)``, shape ``(n,)``."""
        return self.evaluate(*self._checked(x, ze))[1]

    def law(self, x, ze) -> np.ndarray:
        """The explicit law ``u_ze(x)``, shape ``(m,)`` (eq. 17)."""
        return self.evaluate(*self._checked(x, ze))[2]

    def alpha3(self, V: float) -> float:
        """The certified decay ``alpha3(V)`` of eq. (8)."""
        raise NotImplementedError

    def eta(self, q: np.ndarray, ze: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The projection ``eta_ze`` at output points ``q`` (shape ``(k, p)``) for state ``x``."""
        raise NotImplementedError

    def eta_lipschitz(self, rho: np.ndarray) -> np.ndarray:
        """An upper bound on ``|grad_q eta_ze(q)|`` over ``|q - ze| <= rho``."""
        raise NotImplementedError

    def radial_level(self, r):
        """``g(r) = min eta_ze(q)`` over ``|q - ze| = r`` and every state (monotone), or None."""
        return None


# ---------------------------------------------------------------------------
# Quadratic certificate from CARE (eq. 11)
# ---------------------------------------------------------------------------
def _is_stabilizable(A: np.ndarray, B: np.ndarray) -> bool:
    """PBH test: rank [A - lambda I, B] = n for every eigenvalue with Re >= 0."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if lam.real >= -1e-12:
            M = np.hstack([A - lam * np.eye(n), B])
            if np.linalg.matrix_rank(M, tol=1e-9 * max(1.0, np.abs(M).max())) < n:
                return False
    return True


class QuadraticCertificate(Certificate):
    """``V_ze(x) = e' P e`` with ``e = x - x_e(z_e)`` and ``u_ze(x) = u_e + K e`` (Example 3).

    Build it from CARE with :meth:`lqr`.  For the paper's double integrator
    (``Q = I``, ``R = 1e-3 I``) this gives the ``K`` and ``P`` of NOTES E3 and
    ``eta_ze(q) = 1.00047 |q - ze|^2`` (eq. 27).

    Parameters
    ----------
    system : LinearSystem
        Provides ``A``, ``B``, ``C``.
    P : ndarray (n, n)
        Positive definite.
    K : ndarray (m, n)
        Feedback gain; ``A + B K`` must be Hurwitz.
    W : ndarray (n, n), optional
        ``Q + K' R K``, so that ``Vdot = -e' W e`` along the law; computed when omitted.
    """

    def __init__(self, system, P, K, W=None) -> None:
        A, B, C = system.A, system.B, system.C
        n, m, p = system.n, system.m, system.p
        self.system = system
        self.P = positive_definite("P", as_matrix("P", P, (n, n)).copy())
        self.K = as_matrix("K", K, (m, n)).copy()
        closed = A + B @ self.K
        if np.linalg.eigvals(closed).real.max() >= 0:
            raise InfeasibleError("K must make A + B K Hurwitz; it does not")
        if W is None:
            W = -(closed.T @ self.P + self.P @ closed)
        self.W = 0.5 * (W + W.T)
        # Equilibrium map of Assumption 1: [A B; C 0] [x_e; u_e] = [0; z_e].
        M = np.block([[A, B], [C, np.zeros((p, m))]])
        rhs = np.vstack([np.zeros((n, p)), np.eye(p)])
        E, *_ = np.linalg.lstsq(M, rhs, rcond=None)
        if not np.allclose(M @ E, rhs, atol=1e-9):
            raise InfeasibleError(
                "system: Assumption 1 fails, not every output z_e is an equilibrium of (A, B, C)"
            )
        self.Ex, self.Eu = E[:n], E[n:]
        self._selector = np.allclose(self.Ex, np.vstack([np.eye(p), np.zeros((n - p, p))]))
        self._zero_ue = not np.any(self.Eu)
        # eta_ze(q) = (q - ze)' S (q - ze), S = (C P^-1 C')^-1 (eq. 27; Schur complement).
        S = np.linalg.inv(C @ np.linalg.solve(self.P, C.T))
        self.quadratic_form = 0.5 * (S + S.T)
        eig = np.linalg.eigvalsh(self.quadratic_form)
        self._eta_min, self._eta_max = float(eig[0]), float(eig[-1])
        self.isotropic = bool(eig[-1] - eig[0] <= 1e-12 * eig[-1])
        # alpha3(V) = c3 V with c3 = min eig(P^-1 W) (NOTES, "Choosing alpha3").
        self.c3 = float(np.min(np.linalg.eigvals(np.linalg.solve(self.P, self.W)).real))
        self._2P = 2.0 * self.P

    @classmethod
    def lqr(cls, system, Q=None, R=None) -> QuadraticCertificate:
        """Solve CARE (eq. 11) ``A'P + PA + Q - P B R^-1 B' P = 0``; ``K = -R^-1 B' P``.

        Parameters
        ----------
        system : LinearSystem
            A system with ``A``, ``B``, ``C`` (e.g. :class:`DoubleIntegrator`).
        Q : ndarray (n, n), optional
            State weight, positive definite (default ``I``).
        R : ndarray (m, m) or float, optional
            Input weight, positive definite (default ``1e-3 I``, as in Sec. IV-B).

        Raises
        ------
        InvalidArgumentError
            Q or R not symmetric positive definite, or of the wrong shape.
        InfeasibleError
            (A, B) is not stabilizable.
        """
        if not all(hasattr(system, k) for k in ("A", "B", "C")):
            raise InvalidArgumentError(
                "system must be a LinearSystem with A, B and C for an LQR certificate, "
                f"got {type(system).__name__}"
            )
        A, B = system.A, system.B
        n, m = system.n, system.m
        Q = np.eye(n) if Q is None else as_matrix("Q", Q, (n, n))
        if R is None:
            R = 1e-3 * np.eye(m)
        elif np.isscalar(R):
            R = positive("R", R) * np.eye(m)
        R = as_matrix("R", R, (m, m))
        positive_definite("Q", Q)
        positive_definite("R", R)
        if not _is_stabilizable(A, B):
            raise InfeasibleError("(A, B) must be stabilizable for an LQR certificate; it is not")
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
        P = 0.5 * (P + P.T)
        K = -np.linalg.solve(R, B.T @ P)
        cert = cls(system, P, K, W=Q + K.T @ R @ K)
        cert.Q, cert.R = Q.copy(), R.copy()
        return cert

    def equilibrium(self, ze: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x_e, u_e) = G(z_e)`` of Assumption 1 (eq. 5 for the double integrator)."""
        return self.Ex @ ze, self.Eu @ ze

    def evaluate(self, x, ze):
        """``V = e'Pe``, ``grad V = 2 P e``, ``u = u_e + K e``, ``e = x - x_e(ze)`` (Example 3, NOTES E2)."""
        if self._selector:
            e = x.copy()
            e[: ze.shape[0]] -= ze
        else:
            e = x - self.Ex @ ze
        Pe = self._2P @ e
        u = self.K @ e
        if not self._zero_ue:
            u = u + self.Eu @ ze
        return 0.5 * float(e @ Pe), Pe, u

    def alpha3(self, V):
        """``alpha3(V) = c3 V`` with ``c3 = min eig(P^-1 (Q + K'RK))``."""
        return self.c3 * V

    def eta(self, q, ze, x=None):
        """``eta_ze(q) = (q - ze)' S (q - ze)`` (eq. 27), for rows of ``q``."""
        dq = np.atleast_2d(q) - ze
        return np.einsum("ij,jk,ik->i", dq, self.quadratic_form, dq)

    def eta_lipschitz(self, rho):
        """``|grad eta| = 2 |S (q - ze)| <= 2 lambda_max(S) rho``."""
        return 2.0 * self._eta_max * np.asarray(rho)

    def radial_level(self, r):
        """``lambda_min(S) r^2``: exact when S is isotropic (``s I``), a lower bound otherwise."""
        if type(r) is float:
            return self._eta_min * r * r
        r = np.asarray(r, dtype=float)
        return self._eta_min * r * r


# ---------------------------------------------------------------------------
# The unicycle pair (12)/(13), corrected per NOTES E4
# ---------------------------------------------------------------------------
_P1 = np.array([[1.0, 1.0], [1.0, 2.0]])
_P1_MAX = float(np.linalg.eigvalsh(_P1)[-1])


def _zbar(e1, e2, c, s):
    """``zb = -R(theta)' (z - ze)`` (eq. 14), elementwise on arrays or floats."""
    return -(c * e1 + s * e2), s * e1 - c * e2


def _unicycle_V(b1, b2):
    """``V = 1/2 zb' P1 zb + 1/4 zb1^4 + 1/4 zb2^4`` (eq. 12 with E4's squares)."""
    return 0.5 * (b1 * b1 + 2.0 * b1 * b2 + 2.0 * b2 * b2) + 0.25 * (b1**4 + b2**4)


_PSI_LO = 1.5 * math.pi  # h'(psi) < 0 here for every r > 0
_PSI_HI = 2.0 * math.pi - math.atan(2.0)  # the quadratic's minimizer: h'(psi) > 0 here for every r > 0


def _radial_scalar(r: float) -> float:
    """``g(r)`` for one radius: safeguarded Newton on ``h'(psi) = 0`` over the bracket."""
    if r <= 0.0:
        return 0.0
    r2 = r * r
    r4 = r2 * r2
    lo, hi = _PSI_LO, _PSI_HI
    ps = 0.5 * (lo + hi)
    cos, sin = math.cos, math.sin
    for _ in range(60):
        c1, s1, c2, s2 = cos(ps), sin(ps), cos(2.0 * ps), sin(2.0 * ps)
        d1 = 0.5 * r2 * (0.5 * s1 + c1) - 0.125 * r4 * s2
        d2 = 0.5 * r2 * (0.5 * c1 - s1) - 0.25 * r4 * c2
        if d2 > 0.0:
            step = d1 / d2
            if abs(step) <= 1e-9:  # Newton converges quadratically: g is exact to rounding
                ps -= step
                break
        if d1 > 0.0:
            hi = ps
        else:
            lo = ps
        nxt = ps - d1 / d2 if d2 > 0.0 else 0.5 * (lo + hi)
        if not lo < nxt < hi:
            nxt = 0.5 * (lo + hi)
        ps = nxt
    return 0.5 * r2 * (1.5 - 0.5 * cos(ps) + sin(ps)) + 0.25 * r4 * (0.75 + 0.25 * cos(2.0 * ps))


def unicycle_radial_level(r):
    """Heading-free level ``g(r) = min over phi of V`` at ``|zb| = r`` (NOTES E6).

    With ``zb = r (cos phi, sin phi)``, ``zb' P1 zb = r^2 (3/2 - 1/2 cos 2phi + sin 2phi)``
    and ``zb1^4 + zb2^4 = r^4 (3/4 + 1/4 cos 4phi)``.  In ``psi = 2 phi`` the
    global minimizer lies in ``[3 pi/2, 2 pi - atan 2]`` for every ``r`` (the
    derivative is negative at the left end and positive at the right end),
    where a safeguarded Newton iteration finds it to machine precision.
    ``g`` is increasing, and ``g(0.3) = 0.0184``.
    """
    if type(r) is float or isinstance(r, (int, np.floating)):
        return _radial_scalar(float(r))
    r_in = np.asarray(r, dtype=float)
    return np.vectorize(_radial_scalar, otypes=[float])(r_in)


class _UnicycleEta:
    """The projection shared by the unicycle and the extended unicycle (eqs. 29, 30)."""

    def eta(self, q, ze, x):
        """``eta_ze([q, theta]) = V_ze([q, theta])`` at the state's heading (eq. 30)."""
        q = np.atleast_2d(q)
        c, s = math.cos(x[2]), math.sin(x[2])
        b1, b2 = _zbar(q[:, 0] - ze[0], q[:, 1] - ze[1], c, s)
        return _unicycle_V(b1, b2)

    def eta_lipschitz(self, rho):
        """``|grad_q V| = |P1 zb + zb^3| <= lambda_max(P1) rho + rho^3``."""
        rho = np.asarray(rho)
        return _P1_MAX * rho + rho**3

    def radial_level(self, r):
        """The heading-free level of NOTES E6 (``d_rot``)."""
        return unicycle_radial_level(r)


class UnicycleCertificate(_UnicycleEta, Certificate):
    """The kinematic unicycle pair: V of eq. (12) (NOTES E4) and the law (13).

    ``V = 1/2 zb' P1 zb + 1/4 zb1^4 + 1/4 zb2^4`` with ``zb = -R(theta)'(z - ze)``
    and ``u = gain [zb1 zb2^2 + 5/4 zb1^3 + zb2^3, zb1 zb2]`` (the paper uses gain 20).
    """

    def __init__(self, gain: float = 20.0) -> None:
        from .systems import Unicycle

        self.system = Unicycle()
        self.gain = positive("gain", gain)

    def evaluate(self, x, ze):
        """V (eq. 12, E4), its gradient in ``[p1, p2, theta]`` and the law (13)."""
        c, s = math.cos(x[2]), math.sin(x[2])
        b1, b2 = _zbar(x[0] - ze[0], x[1] - ze[1], c, s)
        g1 = b1 + b2 + b1**3
        g2 = b1 + 2.0 * b2 + b2**3
        V = _unicycle_V(b1, b2)
        grad = np.array([-(c * g1 - s * g2), -(s * g1 + c * g2), g1 * b2 - g2 * b1])
        k = self.gain
        u = np.array([k * (b1 * b2 * b2 + 1.25 * b1**3 + b2**3), k * b1 * b2])
        return V, grad, u

    def alpha3(self, V):
        """``alpha3(V) = 5/2 (alpha2^-1(V))^4`` with ``alpha2(r) = lmax(P1)/2 r^2 + 1/2 r^4`` (Example 4)."""
        r2 = -0.5 * _P1_MAX + math.sqrt(0.25 * _P1_MAX**2 + 2.0 * V)
        return 2.5 * r2 * r2


class ExtendedUnicycleCertificate(_UnicycleEta, Certificate):
    """The extended unicycle pair (Sec. IV-C) with ``W = V + 1/2 |e|^2``, ``e = (v - u1, w - u2)``.

    Parameters
    ----------
    law : {"backstepping", "paper"}
        ``"backstepping"`` (default, certified, NOTES E5):
        ``a = du1/dt + g1 - k e1``, ``q = du2/dt - (g1 zb2 - g2 zb1) - k e2``
        with ``g = grad_zb V``, so that ``dW/dt = Vdot(u1, u2) - k |e|^2 <= 0``.
        ``"paper"``: the law printed in Sec. IV-C, ``a = -e1 + du1/dt``,
        ``q = -e2 + du2/dt``.  It reproduces Fig. 3, but W is *not* a
        Lyapunov function for it (NOTES E5), so it may not serve the filter.
    k : float
        Damping of the velocity error (the paper's law uses 1).
    gain : float
        Gain of the kinematic law (13) (20 in the paper).
    """

    def __init__(self, law: str = "backstepping", k: float = 1.0, gain: float = 20.0) -> None:
        from .systems import ExtendedUnicycle

        if law not in ("backstepping", "paper"):
            raise InvalidArgumentError(f"law must be 'backstepping' or 'paper', got {law!r}")
        self.system = ExtendedUnicycle()
        self.law_name = law
        self.certified = law == "backstepping"
        self.k = positive("k", k)
        self.gain = positive("gain", gain)

    def evaluate(self, x, ze):
        """W, its gradient in ``[p1, p2, theta, v, w]``, and the law (E5)."""
        c, s = math.cos(x[2]), math.sin(x[2])
        v, w = x[3], x[4]
        b1, b2 = _zbar(x[0] - ze[0], x[1] - ze[1], c, s)
        G = self.gain
        u1 = G * (b1 * b2 * b2 + 1.25 * b1**3 + b2**3)
        u2 = G * b1 * b2
        e1, e2 = v - u1, w - u2
        g1 = b1 + b2 + b1**3
        g2 = b1 + 2.0 * b2 + b2**3
        # Jacobian of (u1, u2) with respect to zb.
        j11 = G * (b2 * b2 + 3.75 * b1 * b1)
        j12 = G * (2.0 * b1 * b2 + 3.0 * b2 * b2)
        j21, j22 = G * b2, G * b1
        # d zb / dt along the actual (v, w).
        db1, db2 = w * b2 - v, -w * b1
        du1 = j11 * db1 + j12 * db2
        du2 = j21 * db1 + j22 * db2
        W = _unicycle_V(b1, b2) + 0.5 * (e1 * e1 + e2 * e2)
        # dW/dzb = g - Ju' e ; dzb/dz = -R', dzb/dtheta = (zb2, -zb1).
        h1 = g1 - (j11 * e1 + j21 * e2)
        h2 = g2 - (j12 * e1 + j22 * e2)
        grad = np.array([-(c * h1 - s * h2), -(s * h1 + c * h2), h1 * b2 - h2 * b1, e1, e2])
        if self.certified:
            k = self.k
            u = np.array([du1 + g1 - k * e1, du2 - (g1 * b2 - g2 * b1) - k * e2])
        else:
            u = np.array([du1 - e1, du2 - e2])
        return W, grad, u

    def alpha3(self, V):
        """No K-infinity decay of W is feasible at ``e = 0`` (NOTES); use ``alpha3="sigma"``."""
        raise InvalidArgumentError(
            "alpha3: the extended unicycle has no decay proportional to W that is feasible "
            "everywhere; use alpha3='sigma' (the default)"
        )
