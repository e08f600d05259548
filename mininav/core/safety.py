"""The safe level ``d(x, z_e)`` taken from the obstacle boundaries (eqs. 23-30).

``d`` is the largest sublevel value such that the projected sublevel set
``{q : eta_ze(q) <= d}`` does not reach an obstacle (Def. 2).  Three
implementations:

* :class:`RadialLevel` - exact, ``d = g(dist(z_e, O))`` when ``eta`` is
  bounded below by a monotone function ``g`` of ``|q - z_e|`` that it attains:
  the isotropic quadratic of eq. (27) (``g(r) = s r^2``) and the heading-free
  unicycle level ``d_rot`` of NOTES E6.  O(circles) per call.
* :class:`QuadraticLevel` - exact for an anisotropic quadratic ``eta`` where
  the obstacle set computes the quadratic minimum (circles: the secular
  equation of the trust-region problem); elsewhere the conservative
  ``lambda_min(S) dist^2`` radial bound.
* :class:`SampledLevel` - the paper's boundary points (eqs. 23, 26, 30), minus
  a rigorous discretization margin (footnote 1) so that it never overstates
  the exact level.

:func:`make_safe_level` picks one by what the certificate and the obstacle
set can do (a radial bound, a quadratic form, boundary samples), not by type.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .._validation import inherits
from ..errors import CertificateWarning, InvalidArgumentError
from ..geometry import Obstacles
from ..model.certificates.base import Certificate
from ..model.certificates.quadratic import QuadraticCertificate

_INF = math.inf

__all__ = [
    "SafeLevel",
    "RadialLevel",
    "SampledDataLevel",
    "QuadraticLevel",
    "SampledLevel",
    "BoxCappedLevel",
    "cap_to_box",
    "level_kind",
    "make_safe_level",
]


class SafeLevel:
    """``d(x, z_e)``, a positive level (Def. 2).  Call it as ``level(x, ze)``."""

    #: True when the level does not depend on the state, ``d(x, z_e) = d(z_e)``: then
    #: :meth:`at_reference` gives it from the reference alone.
    reference_only = False

    def __call__(self, x: np.ndarray, ze: np.ndarray) -> float:
        raise NotImplementedError

    def at_reference(self, z: tuple) -> float:
        """``d(z_e)`` (Def. 2; eq. 26 for a radial level) at the reference ``z``, a tuple of Python floats,
        for a level with :attr:`reference_only`: the same value as ``self(x, np.array(z))``, without
        numpy (the discrete governor's test along the path calls it many times a step)."""
        raise NotImplementedError(f"{type(self).__name__} depends on the state: call it as level(x, ze)")

    def batch(self, X: np.ndarray, Ze: np.ndarray) -> np.ndarray:
        """The level at the rows of ``X`` (N, n) and ``Ze`` (N, p): shape ``(N,)``.

        The default loops :meth:`__call__`; :class:`RadialLevel` vectorizes it.
        """
        return np.array([self(x, ze) for x, ze in zip(X, Ze, strict=True)], dtype=float).reshape(len(X))

    def upper_along(self, Ze):
        """A bound on the level near the references: ``f(delta, rows=None)``, or None (the default).

        ``f`` bounds ``d(x, ze')`` from above for every state ``x`` and every ``ze'`` within ``delta``
        of ``ze`` (``Ze`` one reference (p,), or N of them (N, p) with ``rows`` selecting them), so
        that the discrete governor skips, without evaluating, the candidates whose test must fail
        (:meth:`~mininav.Governor.step`, ``bound=``): along an arc-length path,
        ``|s(tau + delta) - s(tau)| <= delta``.
        """
        return None


class RadialLevel(SafeLevel):
    """Exact ``d(z_e) = g(max(0, dist(z_e, O)))`` (eq. 26 for isotropic eta; ``d_rot`` of NOTES E6).

    Parameters
    ----------
    radial : callable
        Increasing ``g(r)`` with ``eta_ze(q) >= g(|q - ze|)`` for every state.
    obstacles : Obstacles
        Only its ``distance`` is used.
    """

    def __init__(self, radial, obstacles: Obstacles) -> None:
        self.radial = radial
        self.obstacles = obstacles

    #: True, unless a subclass computes ``d`` its own way (overrides ``__call__``: set per class, once).
    reference_only = True

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "reference_only" not in cls.__dict__:
            cls.reference_only = cls.__call__ is RadialLevel.__call__

    def __call__(self, x, ze):
        dist = self.obstacles.distance(ze)
        if dist == _INF:
            return _INF
        return float(self.radial(0.0 if dist < 0.0 else dist))  # max(dist, 0.0), without the call

    def at_reference(self, z: tuple) -> float:
        dist = self.obstacles.distance_at(z)
        if dist == _INF:
            return _INF
        return float(self.radial(0.0 if dist < 0.0 else dist))

    def batch(self, X: np.ndarray, Ze: np.ndarray) -> np.ndarray:
        """The level at the rows of ``X`` and ``Ze``, in one vectorized distance query."""
        dist = np.asarray(self.obstacles.distance(np.asarray(Ze, float)), dtype=float)
        finite = dist < np.inf
        if finite.all():  # the common case, without the masks
            return np.asarray(self.radial(np.maximum(dist, 0.0)), dtype=float)
        out = np.full(dist.shape, np.inf)
        out[finite] = np.asarray(self.radial(np.maximum(dist[finite], 0.0)), dtype=float)
        return out

    def upper_along(self, Ze):
        """``g(max(0, dist(ze) + delta))`` from above: ``dist`` is 1-Lipschitz and ``g`` increasing (see
        the base).  ``g`` is read from a table of its values on a geometric grid of radii (built once),
        at the first grid radius at or above the argument: an upper bound at the cost of a lookup,
        whatever ``g`` costs (the unicycles' solve a Newton iteration per radius)."""
        dist0 = np.asarray(self.obstacles.distance(np.asarray(Ze, float)), dtype=float)
        radii, values = self._upper_table()

        def f(delta, rows=None):
            d0 = dist0 if rows is None else dist0[rows]
            r = np.maximum(d0 + np.asarray(delta, dtype=float), 0.0)
            with np.errstate(invalid="ignore"):
                idx = np.searchsorted(radii, np.where(np.isfinite(r), r, np.inf), side="left")
            return np.where(idx < len(radii), values[np.minimum(idx, len(radii) - 1)], np.inf)

        return f

    def _upper_table(self):
        """``(r_j, g(r_j))``: 0, then 1e-4 m growing by 1 % a step up to 1e4 m (cached)."""
        table = self.__dict__.get("_table")
        if table is None:
            radii = np.r_[0.0, 1e-4 * 1.01 ** np.arange(int(np.ceil(np.log(1e8) / np.log(1.01))) + 1)]
            values = np.maximum.accumulate(np.asarray(self.radial(radii), dtype=float))
            table = self._table = (radii, values)
        return table


class SampledDataLevel(RadialLevel):
    """The level of a controller designed for its sampling period ``h``: the held interval stays clear.

    ``d_h(z_e) = g(rho(dist(z_e, O)))``, a :class:`RadialLevel` (only the
    obstacles' ``distance`` is used):

    * linear plants: ``g(r) = s_h r^2`` with ``s_h`` the hold factor of
      :class:`~mininav.model.discrete.DiscreteQuadraticCertificate` (the
      output's ellipse over the whole held interval), ``rho(r) = r``;
    * nonlinear plants: ``g`` the certificate's radial level, shrunk by the
      output's travel within one hold (a Lipschitz margin, Breeden et al.
      2022): ``rho(r)`` is the largest ``rho`` with ``rho + h vbar(rho) <= r``,
      ``vbar`` a bound on ``|z'|`` on ``{V <= g(rho)}``, tabulated (``table``).

    Parameters
    ----------
    radial : callable
        ``g(r)``, increasing.
    obstacles : Obstacles
    dt : float
        The period [s].
    table : (r, rho) arrays, optional
        The margin ``rho(r)``, increasing and concave (linear interpolation
        never overstates it); beyond its end, its last value.  None: ``rho(r) = r``.
    """

    def __init__(self, radial, obstacles: Obstacles, dt: float, table=None) -> None:
        self.dt = float(dt)
        self.table = table
        #: ``g``, before the margin ``rho`` (the certificate's radial level).
        self.base_radial = radial
        if table is None:
            super().__init__(radial, obstacles)
            return
        r_tab, rho_tab = (np.asarray(a, dtype=float) for a in table)

        def shrunk(r):
            rho = np.interp(r, r_tab, rho_tab)
            return radial(float(rho) if np.ndim(rho) == 0 else rho)

        super().__init__(shrunk, obstacles)


class TableRows:
    """Row ``i``'s piecewise-linear table ``(r_i, rho_i)`` read at one argument a row: ``np.interp``
    row by row, bit for bit, in one expression (N robots, each with its own :class:`SampledDataLevel`
    table).

    Parameters
    ----------
    tables : sequence of (r, rho)
        Each an increasing grid and its values, all of the same length (the grids of
        :func:`~mininav.model.discrete.hold_margin_table`, evenly spaced from 0).
    """

    def __init__(self, tables) -> None:
        XP = np.array([np.asarray(t[0], dtype=float) for t in tables])
        FP = np.array([np.asarray(t[1], dtype=float) for t in tables])
        if XP.ndim != 2 or XP.shape != FP.shape or XP.shape[1] < 2:
            raise InvalidArgumentError("tables must be (r, rho) pairs of one length (>= 2) each")
        self.XP, self.FP = XP, FP
        self._width = XP.shape[1]
        self._x0, self._xl = XP[:, 0].copy(), XP[:, -1].copy()
        self._f0, self._fl = FP[:, 0].copy(), FP[:, -1].copy()
        self._step = (self._xl - self._x0) / (self._width - 1)  # the guess of the cell; checked below
        with np.errstate(divide="ignore", invalid="ignore"):
            slopes = (FP[:, 1:] - FP[:, :-1]) / (XP[:, 1:] - XP[:, :-1])
        self._finite = bool(np.all(np.isfinite(slopes)))  # then slope * 0 + rho_j is rho_j on the grid
        self._slopes = np.concatenate([slopes, np.zeros((len(XP), 1))], axis=1).ravel()
        self._xp, self._fp = XP.ravel(), FP.ravel()

    def __call__(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``np.interp(x[k], r_i, rho_i)`` with ``i = rows[k]`` (``x`` finite)."""
        xp, W, last = self._xp, self._width, self._width - 1
        x0 = self._x0[rows]
        with np.errstate(divide="ignore", invalid="ignore"):
            guess = np.floor((x - x0) / self._step[rows])
        j = np.clip(np.nan_to_num(guess, nan=0.0), 0, last - 1).astype(np.intp)
        base = rows * W
        for _ in range(W):  # XP[j] <= x < XP[j + 1]: the guess is off by a cell at most
            at = base + j
            down = (xp[at] > x) & (j > 0)
            up = (xp[at + 1] <= x) & (j < last - 1)
            if not down.any() and not up.any():
                break
            j = j - down + up
        at = base + j
        xj = xp[at]
        out = self._slopes[at] * (x - xj) + self._fp[at]
        if not self._finite:
            out = np.where(xj == x, self._fp[at], out)
        high = x >= self._xl[rows]
        if high.any():
            out = np.where(high, self._fl[rows], out)
        low = x < x0
        if low.any():
            out = np.where(low, self._f0[rows], out)
        return out


class QuadraticLevel(SafeLevel):
    """Exact ``d(z_e) = min over O of (q - ze)' S (q - ze)`` (eqs. 26-27, no discretization).

    Needs an obstacle set that computes the minimum
    (:meth:`~mininav.geometry.Obstacles.quadratic_minimum`; circles do, by the
    secular equation of the trust-region problem).
    """

    def __init__(self, S: np.ndarray, obstacles: Obstacles) -> None:
        minimum = obstacles.quadratic_minimum(S)
        if minimum is None:
            raise InvalidArgumentError(
                f"obstacles of type {type(obstacles).__name__} cannot compute the exact quadratic minimum; "
                "use make_safe_level, which falls back to the conservative lambda_min(S) r^2 bound"
            )
        self.S = np.asarray(S, float)
        self.obstacles = obstacles
        self._minimum = minimum

    def __call__(self, x, ze):
        return self._minimum(ze)


class SampledLevel(SafeLevel):
    """The paper's boundary-point level (eqs. 23, 26, 30), made conservative.

    ``d = min_i [eta(q_i) - delta_i L(|q_i - ze| + delta_i)]`` where ``delta_i``
    bounds the distance from any boundary point to the nearest sample and
    ``L(rho)`` bounds ``|grad eta|`` within ``rho`` of ``z_e``.  With
    ``margin=False`` it is the paper's level exactly (it may then overstate the
    true level by the discretization error, footnote 1).

    Parameters
    ----------
    certificate : Certificate
        Provides ``eta(q, ze, x)`` and ``eta_lipschitz(rho)``.
    obstacles : Obstacles
        Must provide :meth:`~mininav.geometry.Obstacles.boundary_samples`.
    points_per_circle : int
        ``M`` of eq. (23) per circle (180 in NOTES).
    margin : bool
        Subtract the discretization margin (default True).
    """

    def __init__(self, certificate, obstacles: Obstacles, points_per_circle: int = 180, margin: bool = True):
        samples = obstacles.boundary_samples(points_per_circle)
        if samples is None:
            raise InvalidArgumentError(
                f"safe_level='sampled' needs boundary samples, which obstacles of type "
                f"{type(obstacles).__name__} do not provide; use safe_level='exact'"
            )
        self.certificate = certificate
        self.obstacles = obstacles
        self.points, self.delta = samples
        self.margin = bool(margin)

    def __call__(self, x, ze):
        if len(self.points) == 0:
            return math.inf
        vals = self.certificate.eta(self.points, ze, x)
        if self.margin:
            rho = np.hypot(self.points[:, 0] - ze[0], self.points[:, 1] - ze[1])
            vals = vals - self.delta * self.certificate.eta_lipschitz(rho + self.delta)
        return max(float(np.min(vals)), 0.0)


class BoxCappedLevel(SafeLevel):
    """A level capped so that the explicit law stays in the input box inside the tube (hard bounds).

    ``d_capped(x, z_e) = min(d(x, z_e), d_box(z_e))`` with ``d_box(z_e)`` the
    certificate's :meth:`~mininav.Certificate.box_level`: the largest level
    whose sublevel set ``{V_ze <= d_box}`` keeps ``u_ze(x)`` in ``[lb, ub]``
    (for the quadratic pair ``min_i (margin_i / |K_i P^-1/2|)^2`` with
    ``margin_i`` the distance of ``u_e(z_e)_i`` to the nearer bound; for the
    unicycles a conservative numerical bound, see
    :func:`~mininav.model.certificates.unicycle.unicycle_box_level`).  Inside
    the capped tube the explicit law is in the box, so the bounded QP is
    always feasible (the law satisfies its row and the box), the fallback is
    in the box, and the governor's invariance argument (eq. 19) holds as for
    any level continuous in ``z_e``: the guarantee keeps its proof.  The
    price is a slower reference where the cap binds (a tube too small for
    the law's gains to fit the box).

    Parameters
    ----------
    level : SafeLevel or callable
        The obstacle level ``d(x, z_e)``.
    certificate : Certificate
        Provides ``box_level(ze, lb, ub)``.
    lb, ub : ndarray (m,)
        The input box.
    """

    def __init__(self, level, certificate, lb, ub) -> None:
        self.level = level
        self.certificate = certificate
        self.lb = np.asarray(lb, dtype=float).copy()
        self.ub = np.asarray(ub, dtype=float).copy()
        self._box = certificate.box_level
        # A cap that does not depend on z_e (u_e = 0: the double integrator, the unicycles) is computed
        # once: box_level(None, lb, ub) gives it, or None when the cap depends on z_e.
        const = self._box(None, self.lb, self.ub)
        self._constant: float | None = None if const is None else float(const)
        own = inherits(
            self, BoxCappedLevel, "__call__"
        )  # a subclass may compute the capped level its own way
        #: ``d_box`` when it is the same for every ``z_e`` (then an upper bound on the level, and so on the
        #: margin of eq. 19's discrete test, :meth:`~mininav.Governor.step`'s ``bound``), else None
        #: (also for a subclass that computes the capped level its own way).
        self.constant_cap: float | None = self._constant if own else None
        #: The inner level's, unless a subclass computes the capped level its own way.
        self.reference_only = own and bool(getattr(level, "reference_only", False))

    def cap(self, ze) -> float:
        """``d_box(z_e)``."""
        if self._constant is not None:
            return self._constant
        return float(self._box(ze, self.lb, self.ub))

    def __call__(self, x, ze):
        d = self.level(x, ze)
        c = self.cap(ze)
        return c if c < d else d

    def at_reference(self, z: tuple) -> float:
        d = self.level.at_reference(z)
        c = self._constant if self._constant is not None else self.cap(np.array(z, dtype=float))
        return c if c < d else d

    def upper_along(self, Ze):
        """The obstacle level's bound, capped by a constant box level (see :meth:`SafeLevel.upper_along`)."""
        probe = getattr(self.level, "upper_along", None)
        inner = probe(Ze) if callable(probe) else None
        cap = self._constant
        if cap is None:
            return inner  # the cap varies with ze: the inner level's bound alone (min <= inner)
        if inner is None:
            return lambda delta, rows=None: np.full(np.shape(delta), cap)
        return lambda delta, rows=None: np.minimum(inner(delta, rows), cap)

    def batch(self, X: np.ndarray, Ze: np.ndarray) -> np.ndarray:
        """The capped level at the rows of ``X`` and ``Ze``."""
        if hasattr(self.level, "batch"):
            inner = self.level.batch(X, Ze)
        else:
            inner = [self.level(x, ze) for x, ze in zip(X, Ze, strict=True)]
        if self._constant is not None:
            return np.minimum(np.asarray(inner, dtype=float), self._constant)
        caps = np.array([self.cap(ze) for ze in np.asarray(Ze, dtype=float)], dtype=float).reshape(len(X))
        return np.minimum(np.asarray(inner, dtype=float), caps)


def make_safe_level(
    certificate, obstacles: Obstacles, kind="exact", points_per_circle: int = 180
) -> SafeLevel:
    """Choose the safe level by what the certificate and the obstacles can do.

    Parameters
    ----------
    kind : {"exact", "sampled", "sampled-raw"} or callable
        ``"exact"`` (default), in this order:

        * an isotropic quadratic eta (eq. 27), or a certificate with a
          ``radial_level`` (the unicycles' heading-free ``d_rot``, NOTES E6):
          :class:`RadialLevel`, which needs only the obstacles' distance;
        * an anisotropic quadratic eta: :class:`QuadraticLevel` where the
          obstacles compute the quadratic minimum, else the certificate's
          conservative radial bound ``lambda_min(S) r^2``;
        * otherwise :class:`SampledLevel` on the obstacles' boundary samples.

        ``"sampled"``: the paper's boundary points with the conservative
        margin (eq. 26; eq. 30 for the unicycles, heading-dependent).
        ``"sampled-raw"``: the paper's level exactly, without margin.
        A callable ``d(x, ze) -> float`` is used as given.
    """
    if callable(kind) and not isinstance(kind, str):
        return kind
    if kind == "exact":
        S = getattr(certificate, "quadratic_form", None)
        if S is not None and not getattr(certificate, "isotropic", False):
            if obstacles.quadratic_minimum(S) is not None:
                return QuadraticLevel(S, obstacles)
        try:
            radial = certificate.radial_level(1.0)
        except NotImplementedError:
            radial = None
        if radial is not None:  # the quadratic pair's is lambda_min(S) r^2: exact when isotropic
            return RadialLevel(certificate.radial_level, obstacles)
        return SampledLevel(certificate, obstacles, points_per_circle)
    if kind in ("sampled", "sampled-raw"):
        return SampledLevel(certificate, obstacles, points_per_circle, margin=kind == "sampled")
    raise InvalidArgumentError(
        f"safe_level must be 'exact', 'sampled', 'sampled-raw' or a callable d(x, ze), got {kind!r}"
    )


def level_kind(level) -> str:
    """Which certificate methods a safe level needs (for :func:`mininav.check_certificate`)."""
    if isinstance(level, RadialLevel):
        return "radial"
    if isinstance(level, SampledLevel):
        return "sampled"
    if isinstance(level, QuadraticLevel):
        return "quadratic"
    return "none"


def cap_to_box(level, certificate, lb, ub, path, system):
    """Bounds are hard limits: the level capped so that the explicit law stays in the box in the tube.

    Warns when the cap is far below the obstacles' level on the path (the reference would crawl).
    """
    if getattr(type(certificate), "box_level", None) is getattr(Certificate, "box_level", None):
        warnings.warn(
            f"certificate {type(certificate).__name__} has no box_level(ze, lb, ub): the safe level is "
            "not capped to the bounds, so the explicit law may leave the box inside the tube; its "
            "fallbacks are clipped to the box, where the guarantee does not cover them",
            CertificateWarning,
            stacklevel=3,
        )
        return level
    capped = BoxCappedLevel(level, certificate, lb, ub)
    worst = (math.inf, 0.0, 0.0)
    for t in np.linspace(0.0, path.length, 5):
        ze = path(float(t))
        x = np.zeros(system.n)
        inner, cap = float(level(x, ze)), capped.cap(ze)
        if 0.0 < inner < math.inf and cap / inner < worst[0]:
            worst = (cap / inner, cap, inner)
    if worst[0] < 0.01:
        lqr = isinstance(certificate, QuadraticCertificate)
        hint = " (e.g. QuadraticCertificate.lqr(system, R=...) with a larger R)" if lqr else ""
        warnings.warn(
            f"the bounds [{lb.tolist()}, {ub.tolist()}] cap the safe level at d = {worst[1]:.3g} where the "
            f"obstacles allow {worst[2]:.3g}: inside the tube the explicit law of "
            f"{type(certificate).__name__} must fit the box, and its gains are too high for it, so the "
            "reference may crawl (the governor's rate c (d - V) is small where d is); a certificate "
            "with gentler gains fits the box" + hint,
            CertificateWarning,
            stacklevel=3,
        )
    return capped
