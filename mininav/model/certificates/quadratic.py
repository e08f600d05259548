"""The quadratic LQR pair from CARE (eq. 11, Example 3; NOTES E2, E3)."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..._validation import as_matrix, inherits, positive, positive_definite
from ...errors import InfeasibleError, InvalidArgumentError
from ..systems import LinearSystem, register_default_certificate
from .base import Certificate

__all__ = ["QuadraticCertificate"]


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

    #: The LQR weights, when built by :meth:`lqr` (None otherwise).
    Q: np.ndarray | None = None
    R: np.ndarray | None = None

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
        # Certified by its maths when Vdot = -e' W e < 0 along the law (W positive definite).
        self.certified = bool(np.linalg.eigvalsh(self.W)[0] > 0.0)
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
        self._2PK = np.vstack([self._2P, self.K])  # one product gives grad V and K e
        # Ex' P Ex as nested float lists, for values_near
        ExPEx = self.Ex.T @ self.P @ self.Ex
        self._ExPEx = (0.5 * (ExPEx + ExPEx.T)).tolist()
        self._n = n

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
            e = x - self.Ex.dot(ze)
        # ndarray.dot, not @: the same BLAS product, bit for bit, at ~0.25 us less per call.
        PeKe = self._2PK.dot(e)
        Pe, u = PeKe[: self._n], PeKe[self._n :]
        if not self._zero_ue:
            u = u + self.Eu.dot(ze)
        return 0.5 * float(e.dot(Pe)), Pe, u

    def value_unchecked(self, x, ze) -> float:
        """``V = e'Pe`` (Example 3) alone, without argument checks: the float :meth:`evaluate` gives,
        without the gradient's and the law's products (the sampled design's hold check evaluates ``V``
        at candidate next states)."""
        if not inherits(self, QuadraticCertificate, "evaluate"):
            return float(self.evaluate(x, ze)[0])
        if self._selector:
            e = x.copy()
            e[: ze.shape[0]] -= ze
        else:
            e = x - self.Ex.dot(ze)
        return 0.5 * float(e.dot(self._2P.dot(e)))

    def values_near(self, x, ze):
        """``V_z(x)`` for references ``z`` near ``ze`` (see the base), expanded exactly about ``ze``:

        ``V_z(x) = V_ze(x) - 2 delta' Ex' P e + delta' Ex' P Ex delta``, ``delta = z - ze``,
        ``e = x - Ex ze``: a quadratic in ``delta`` whose coefficients are computed once, so that each
        call is a few float operations instead of :meth:`evaluate`'s array products.  It agrees
        with :meth:`evaluate` to rounding (within 1e-13 of the size of ``V`` and of its terms).
        """
        if not inherits(self, QuadraticCertificate, "evaluate"):
            return super().values_near(x, ze)
        if self._selector:
            e = x.copy()
            e[: ze.shape[0]] -= ze
            Pe = self.P.dot(e)
            g = Pe[: ze.shape[0]].tolist()  # Ex' P e, Ex = [I; 0]
        else:
            e = x - self.Ex.dot(ze)
            Pe = self.P.dot(e)
            g = self.Ex.T.dot(Pe).tolist()
        V0 = float(e.dot(Pe))
        M = self._ExPEx
        z0 = ze.tolist()
        if len(z0) == 2:
            (a, b), (_, c) = M
            g0, g1 = g
            r0, r1 = z0

            def value2(z):
                d0, d1 = z[0] - r0, z[1] - r1
                return V0 - 2.0 * (d0 * g0 + d1 * g1) + (a * d0 * d0 + 2.0 * b * d0 * d1 + c * d1 * d1)

            return value2

        def value(z):
            d = [zi - ri for zi, ri in zip(z, z0, strict=True)]
            lin = sum(di * gi for di, gi in zip(d, g, strict=True))
            quad = sum(
                di * sum(mij * dj for mij, dj in zip(row, d, strict=True))
                for di, row in zip(d, M, strict=True)
            )
            return V0 - 2.0 * lin + quad

        return value

    def evaluate_batch(self, X, Ze):
        """:meth:`evaluate` over the rows of ``X`` (N, n) and ``Ze`` (N, p), with the same maths."""
        if not inherits(self, QuadraticCertificate, "evaluate"):
            return super().evaluate_batch(X, Ze)
        E = X - Ze @ self.Ex.T
        G = E @ self._2P.T
        U = E @ self.K.T
        if not self._zero_ue:
            U = U + Ze @ self.Eu.T
        return 0.5 * np.einsum("ij,ij->i", E, G), G, U

    def value_batch(self, X, Ze):
        """``V = e'Pe`` (Example 3) alone over the rows: :meth:`evaluate_batch`'s first answer, the same
        floats, without the gradient's and the law's products (the batched governor's test evaluates
        only ``V``)."""
        if not inherits(self, QuadraticCertificate, "evaluate", "evaluate_batch"):
            return self.evaluate_batch(X, Ze)[0]
        E = X - Ze @ self.Ex.T
        return 0.5 * np.einsum("ij,ij->i", E, E @ self._2P.T)

    def alpha3_batch(self, V):
        """:meth:`alpha3` over an array of values."""
        return (
            self.c3 * np.asarray(V, dtype=float)
            if inherits(self, QuadraticCertificate, "alpha3")
            else super().alpha3_batch(V)
        )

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

    def box_level(self, ze, lb, ub):
        """``min_i ((distance of u_e(ze)_i to the nearer bound) / |K_i P^-1/2|)^2``: the law's box level.

        Inside ``{e' P e <= d}``, ``|K_i e| <= sqrt(d) |K_i P^-1/2|`` (Cauchy-Schwarz in the
        ``P`` metric, attained), so ``u = u_e + K e`` stays in ``[lb, ub]`` exactly when ``d``
        is at most this.  0 when ``u_e(ze)`` itself is outside the box.
        """
        kn = self.__dict__.get("_row_norms")
        if kn is None:  # |K_i P^-1/2| = sqrt(K_i P^-1 K_i')
            kn = self._row_norms = np.sqrt(np.einsum("ij,ji->i", self.K, np.linalg.solve(self.P, self.K.T)))
        if ze is None:  # the same for every z_e only when u_e = 0
            if not self._zero_ue:
                return None
            ze = np.zeros(self.Eu.shape[1])
        ue = self.Eu @ np.asarray(ze, dtype=float)
        margin = np.minimum(np.asarray(ub, dtype=float) - ue, ue - np.asarray(lb, dtype=float))
        if np.any(margin < 0.0):
            return 0.0
        with np.errstate(divide="ignore"):
            ratio = np.where(kn > 0.0, margin / np.where(kn > 0.0, kn, 1.0), np.inf)
        return float(np.min(ratio) ** 2)

    def radial_level(self, r):
        """``lambda_min(S) r^2``: exact when S is isotropic (``s I``), a lower bound otherwise."""
        if type(r) is float:
            return self._eta_min * r * r
        r = np.asarray(r, dtype=float)
        return self._eta_min * r * r


register_default_certificate(
    LinearSystem, lambda system: QuadraticCertificate.lqr(system, Q=system.Q, R=system.R)
)
