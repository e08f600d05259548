"""The dynamic path-following controller (eqs. 17-19) around the QP of Remark 5.

One direction, no back and forth::

    tau -> z_e = s(tau) -> V, grad V, u_ze -> d(x, z_e) -> tau' (eq. 19)
        -> nu(t, x) -> QP filter (or the explicit law) -> u, tau', StepInfo
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable

import numpy as np

from ._validation import as_vector, check_tau, check_time, in_range, positive
from .errors import CertificateWarning, InfeasibleError, InvalidArgumentError
from .filter import MinimallyInvasiveFilter
from .filter.core import decay_fraction, parse_bounds
from .filter.rows import NU_OVERFLOW as _NU_OVERFLOW
from .filter.rows import reason_text
from .geometry import Obstacles, Path
from .governor import Governor
from .info import ControlOutcome, FilterOutcome, StepInfo
from .model.certificates.base import Certificate
from .model.certificates.check import check_certificate as _check_certificate
from .model.certificates.check import enforce as _enforce_certificate
from .safety import BoxCappedLevel, QuadraticLevel, RadialLevel, SampledLevel, make_safe_level
from .sampled_design import SampledDesign

__all__ = ["PathFollowingController"]

_NAN = float("nan")
_INF = math.inf
_F64 = np.dtype(np.float64)
_isfinite = math.isfinite
#: ``_new(ControlOutcome, (...))`` builds the named tuple in C (~0.25 us less than ``ControlOutcome(...)``).
_new = tuple.__new__


def _check_nominal_signature(nominal, n: int) -> None:
    """Refuse a nominal that cannot be called as ``nominal(t, x)`` (it would fail at every step).

    Callables without an introspectable signature (builtins, some C extensions) are accepted: their
    first call tells.  ``functools.partial``, bound methods, callable objects and ``*args`` work.
    """
    try:
        sig = inspect.signature(nominal)
    except (TypeError, ValueError):
        return
    try:
        sig.bind(0.0, np.zeros(n))
    except TypeError as exc:
        name = getattr(nominal, "__name__", None) or type(nominal).__name__
        raise InvalidArgumentError(
            f"nominal must be callable as nominal(t, x) -> u (t the time in s, x the state, as "
            f"python-control and scipy call controllers), got {name}{sig}: {exc}; "
            "for a policy of the state alone, pass lambda t, x: policy(x)"
        ) from None


def _level_kind(level) -> str:
    """Which certificate methods a safe level needs (for :func:`mininav.check_certificate`)."""
    if isinstance(level, RadialLevel):
        return "radial"
    if isinstance(level, SampledLevel):
        return "sampled"
    if isinstance(level, QuadraticLevel):
        return "quadratic"
    return "none"


def _cap_to_box(level, certificate, lb, ub, path, system):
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
        warnings.warn(
            f"the bounds [{lb.tolist()}, {ub.tolist()}] cap the safe level at d = {worst[1]:.3g} where the "
            f"obstacles allow {worst[2]:.3g}: inside the tube the explicit law of "
            f"{type(certificate).__name__} must fit the box, and its gains are too high for it, so the "
            "reference will crawl; a certificate with gentler gains fits the box (e.g. "
            "QuadraticCertificate.lqr(system, R=...) with a larger R)",
            CertificateWarning,
            stacklevel=3,
        )
    return capped


class PathFollowingController:
    """The paper's controller: a reference governor on a path, with a safe tube.

    ``u = u_{s(tau)}(x)`` (eq. 17) or, with a solver, the minimally invasive
    QP around a nominal controller (Remark 5); ``tau' = max{0, min{c (d - V),
    2T - tau}}`` (eq. 19, NOTES E1).

    Parameters
    ----------
    system : ControlAffineSystem
    path : Path
        Normalized path with endpoint (Def. 1), in the output space.
    obstacles : Obstacles
        Any obstacle set (:class:`~mininav.Circles`, ...).
    certificate : Certificate, optional
        Default: the system's certified pair.
    c : float
        Governor gain (10 in the paper).
    nominal : callable, optional
        ``nu(t, x) -> u`` of length m; None: the explicit law itself.  A
        callable whose signature cannot take ``(t, x)`` is refused here.  An
        output of the wrong shape raises; an exception or a non-finite or
        overflowing output (``|nu| > 1e15 max(1, |u_ze(x)|)``) falls back to the
        explicit law (``"nominal_raised"``, ``"nominal_nonfinite"``).
    solver : str or None
        A backend name (``"osqp"``, ``"clarabel"``, ``"closed-form"``,
        ``"daqp"``, ``"qpsolvers:<name>"``), or None for the explicit law with
        no QP.
    safe_level : "exact", "sampled", "sampled-raw" or callable
        How ``d`` is computed (:func:`mininav.safety.make_safe_level`).
    alpha3, sigma, bounds, slack, rtol, time_limit, solver_options
        Passed to :class:`MinimallyInvasiveFilter` (``sigma`` defaults to the given certificate's
        :attr:`~mininav.Certificate.decay_fraction`, else 0.5).  ``bounds`` are hard
        limits: the safe level is capped
        (:class:`~mininav.safety.BoxCappedLevel`, the certificate's
        ``box_level``) so that the explicit law stays in the box inside the
        tube, which keeps the bounded QP feasible and its fallback in the box
        (a fallback outside the tube is clipped to it).  With ``solver=None``
        the explicit law is clipped to the box, which it never leaves inside
        the capped tube.
    strict : bool or "nominal"
        True: raise on a solver or nominal failure instead of falling back.
        ``"nominal"``: raise on a nominal failure (it raised, or returned a
        non-finite or overflowing input) while solver hiccups still fall back.
    points_per_circle : int
        Boundary samples per circle for the sampled levels (eq. 23).
    floor : float
        Relative floor ``phi`` in ``[0, 1)`` of the filter's CLF row
        (default 1e-4).  Inside the small set ``V < phi d`` the row is relaxed
        to ``<grad V, f(x, u)> <= -alpha3 + floor_rate (phi d - V)``, so the
        nominal acts freely very near the reference.  Without it the QP's
        answer is discontinuous at ``V = 0`` (the row ``L_g V u <= b``
        vanishes there, but its direction depends on the direction of
        ``x - x_e``): a start at rest on the path then chatters and stalls
        an adaptive integrator.  The tube is unaffected (at ``V >= phi d``
        the row is exact, and ``phi < 1``); convergence becomes practical, to
        ``V <= phi d(s*)``, inside which the nominal acts.  ``floor=0`` gives
        the unrelaxed QP of Remark 5.
    floor_rate : float
        Rate [1/s] of the relaxation (default 10).
    dt : float, optional
        The sampling period [s] the controller is designed for, under a
        zero-order hold: safe *between* samples (Concepts, "Sampled data";
        :meth:`for_period`).  With ``bounds`` and a QP, the nominal is
        saturated to the box before the filter (the constraints are the
        same; ``StepInfo.nominal`` keeps the nominal as given).  None
        (default): continuous time.
    check_certificate : bool
        True (default): a user's certificate (``certified = False``, the
        default of a subclass) is checked at construction
        (:func:`mininav.check_certificate`: shapes, the gradient, eq. (8)
        along the explicit law at states near the path, the safe level's
        methods and claim), and a failure raises
        :class:`~mininav.InvalidArgumentError`.  False: only the structure is
        checked, with a :class:`~mininav.CertificateWarning` unless the
        class says ``certified = True``.  The shipped pairs are not checked
        (certified by their maths).  The report is kept as
        ``certificate_report``.
    nominal_batched : bool
        True: the nominal also takes N states at once, ``nominal(t, X)`` with
        ``X`` (N, n) returning (N, m), and :meth:`step_batch` calls it once
        per batch (``step`` still calls it with one state).  False (default):
        :meth:`step_batch` calls it once per row, with a
        :class:`~mininav.MininavWarning`.

    Raises
    ------
    InfeasibleError
        The path touches or crosses an obstacle (the message gives the arc
        length and the circle).
    InvalidArgumentError
        A bad argument, or a user's certificate that fails its check.
    """

    def __init__(
        self,
        system,
        path: Path,
        obstacles: Obstacles,
        certificate=None,
        c: float = 10.0,
        nominal: Callable | None = None,
        solver: str | None = "osqp",
        *,
        safe_level="exact",
        alpha3="sigma",
        sigma: float | None = None,
        bounds=None,
        dt: float | None = None,
        slack: float | None = None,
        rtol: float = 1e-6,
        time_limit: float | None = None,
        strict: bool = False,
        solver_options: dict | None = None,
        points_per_circle: int = 180,
        floor: float = 1e-4,
        floor_rate: float = 10.0,
        check_certificate: bool = True,
        nominal_batched: bool = False,
    ) -> None:
        # The arguments as given, for replace() and for_period() (a copy with some of them changed).
        self._init_args = {k: v for k, v in locals().items() if k != "self"}
        if not isinstance(path, Path):
            raise InvalidArgumentError(f"path must be a mininav.Path, got {type(path).__name__}")
        if not isinstance(obstacles, Obstacles):
            raise InvalidArgumentError(
                "obstacles must be a mininav obstacle set (Circles, or any mininav.Obstacles), "
                f"got {type(obstacles).__name__}"
            )
        if not hasattr(system, "lie_derivatives"):
            raise InvalidArgumentError(
                f"system must be a mininav.ControlAffineSystem, got {type(system).__name__}"
            )
        if path.dim != system.p:
            raise InvalidArgumentError(
                f"path lives in R^{path.dim}, but the system's output z is in R^{system.p}"
            )
        if len(obstacles) and obstacles.dim != system.p:
            raise InvalidArgumentError(
                f"obstacles live in R^{obstacles.dim}, but the system's output z is in R^{system.p}"
            )
        if nominal is not None and not callable(nominal):
            raise InvalidArgumentError(
                f"nominal must be a callable nu(t, x) or None, got {type(nominal).__name__}"
            )
        if nominal is not None:
            _check_nominal_signature(nominal, system.n)
        if not (isinstance(strict, (bool, np.bool_)) or (isinstance(strict, str) and strict == "nominal")):
            raise InvalidArgumentError(f"strict must be True, False or 'nominal', got {strict!r}")
        clearance, arc, idx = obstacles.path_clearance(path)
        if clearance <= 0.0:
            raise InfeasibleError(
                f"path passes through {obstacles.describe(idx)} at arc length {arc:.4g}: the safe level d "
                "is 0 there; the path must keep a positive clearance"
            )
        self.system = system
        self.path = path
        self.obstacles = obstacles
        self.certificate = system.default_certificate() if certificate is None else certificate
        # The given pair's decay fraction (a designed pair for dt below is a new object without it).
        sigma = decay_fraction(self.certificate, sigma)
        if self.certificate.system is not None and self.certificate.system.n != system.n:
            raise InvalidArgumentError(
                f"certificate is for a system with n={self.certificate.system.n}, "
                f"got system with n={system.n}"
            )
        #: The sampling period [s] the controller is designed for (None: continuous time).
        self.dt = None if dt is None else positive("dt", dt)
        self._design = None
        if self.dt is not None:  # the DARE pair, the level with the motion between samples, ...
            self._design = SampledDesign(system, path, obstacles, self.certificate, self.dt, safe_level)
            self.certificate = self._design.certificate
        self.governor = Governor(c, path.length)
        self.c = self.governor.c
        if (
            isinstance(points_per_circle, bool)
            or not isinstance(points_per_circle, (int, np.integer))
            or points_per_circle < 3
        ):
            raise InvalidArgumentError(
                f"points_per_circle must be an integer >= 3, got {points_per_circle!r}"
            )
        self.level = (
            make_safe_level(self.certificate, obstacles, safe_level, points_per_circle)
            if self._design is None
            else self._design.level
        )
        # A user's certificate is checked, not trusted (mininav.check_certificate; shipped pairs skip it).
        report = _check_certificate(
            self.certificate, system, path, level=_level_kind(self.level), numeric=bool(check_certificate)
        )
        _enforce_certificate(report, "PathFollowingController", check=bool(check_certificate))
        self.certificate_report = report
        self.nominal = nominal
        #: The nominal also takes N states: ``nominal(t, X)`` with X (N, n) -> (N, m) (:meth:`step_batch`).
        self.nominal_batched = bool(nominal_batched)
        #: True: solver and nominal faults raise; "nominal": nominal faults raise, solver hiccups fall back.
        self.strict: bool | str = "nominal" if isinstance(strict, str) else bool(strict)
        self._strict_nominal = bool(self.strict)
        self.solver = solver
        self.filter = None
        if solver is not None:
            self.filter = MinimallyInvasiveFilter(
                system,
                self.certificate,
                solver,
                alpha3=alpha3,
                sigma=sigma,
                bounds=bounds,
                slack=slack,
                rtol=rtol,
                time_limit=time_limit,
                strict=self.strict is True,
                solver_options=solver_options,
                check_certificate=report,
            )
        elif slack is not None:
            raise InvalidArgumentError("slack needs a QP: give solver= (e.g. 'osqp'), not None")
        # Bounds are hard limits, for the QP and for the explicit law alike (solver=None clips the law,
        # a no-op inside the capped tube).
        self._box: tuple[np.ndarray, np.ndarray] | None = None
        if self.filter is not None and self.filter.lb is not None and self.filter.ub is not None:
            self.level = _cap_to_box(
                self.level, self.certificate, self.filter.lb, self.filter.ub, path, system
            )
        elif self.filter is None and bounds is not None:
            self._box = parse_bounds(bounds, system.m)
            self.level = _cap_to_box(self.level, self.certificate, *self._box, path, system)
        self._floor = in_range("floor", floor, 0.0, 1.0, low_open=False)
        self._floor_rate = positive("floor_rate", floor_rate)
        if self._floor >= 1.0:
            raise InvalidArgumentError(f"floor must lie in [0, 1), got {floor!r}")
        self._n, self._m = system.n, system.m
        self._shape_u = (system.m,)
        self._evaluate = self.certificate.evaluate
        self.clearance = clearance
        #: A controller designed for a period with bounds saturates the nominal to the box before the filter
        #: (:meth:`for_period`; Concepts, "Sampled data", item 5); None otherwise.
        self._nu_box: tuple[np.ndarray, np.ndarray] | None = None
        self._nu_box_lists: tuple[list, list] = ([], [])
        if self._design is not None:
            self._design.floor = self._floor
            self._design.sigma = self.filter.sigma if self.filter is not None else 1.0
            self.control = self._control_held  # type: ignore[method-assign]
            if self.filter is not None and self.filter.lb is not None and self.filter.ub is not None:
                self._nu_box = (self.filter.lb, self.filter.ub)
                self._nu_box_lists = (self.filter.lb.tolist(), self.filter.ub.tolist())

    def _nominal(self, t, x, u_ze):
        """``nu(t, x)``, checked.  Returns ``(nu, failure_code, failure_detail)``."""
        try:
            raw = self.nominal(t, x)
        except Exception as exc:
            if self._strict_nominal:
                raise
            return u_ze, "nominal_raised", reason_text("nominal_raised", exc=f"{type(exc).__name__}: {exc}")
        if type(raw) is np.ndarray and raw.dtype is _F64 and raw.shape == self._shape_u:
            if math.hypot(*raw.tolist()) <= _NU_OVERFLOW:  # finite and small (NaN and inf fail it)
                return raw, None, None
            nu = raw
        else:
            try:
                nu = np.asarray(raw, dtype=float)
            except (TypeError, ValueError):
                raise InvalidArgumentError(
                    f"nominal(t, x) must return a numeric input of shape ({self._m},), "
                    f"got {type(raw).__name__}"
                ) from None
        if nu.shape != self._shape_u:
            if nu.size != self._m or nu.dtype == object:
                raise InvalidArgumentError(
                    f"nominal(t, x) must return an input of shape ({self._m},), got shape {np.shape(raw)}"
                )
            nu = nu.reshape(-1)
        nl = nu.tolist()
        if not all(map(math.isfinite, nl)):
            if self._strict_nominal:
                raise InvalidArgumentError(f"nominal(t, x) returned a non-finite input {nl}")
            return u_ze, "nominal_nonfinite", reason_text("nominal_nonfinite")
        if not self._small(nl, u_ze):
            if self._strict_nominal:
                raise InvalidArgumentError(
                    f"nominal(t, x) returned an overflowing input {nl}: larger than 1e15 max(1, |u_ze(x)|)"
                )
            size = math.hypot(*nl)
            detail = f"{reason_text('nominal_nonfinite')}: |nu| = {size:.3g} > 1e15 max(1, |u_ze(x)|)"
            return u_ze, "nominal_nonfinite", detail
        return nu, None, None

    @staticmethod
    def _small(nl, u_ze) -> bool:
        """``|nu| <= 1e15 max(1, |u_ze(x)|)``: a larger nominal is treated like NaN."""
        size = math.hypot(*nl)
        return size <= _NU_OVERFLOW or size <= _NU_OVERFLOW * max(1.0, math.hypot(*u_ze.tolist()))

    # ------------------------------------------------------------------ step
    def control(self, t: float, x: np.ndarray, tau: float, nu: np.ndarray | None = None) -> ControlOutcome:
        """One control step without argument checks: the fast path of loops and simulators.

        ``x`` must be a finite float64 array of length n, ``tau`` a float in
        ``[0, 2T]``, and ``nu`` (an external action that replaces the nominal
        for this call; needs a QP) None or a finite float64 array of length m.
        :meth:`step` checks its arguments and calls this.

        Returns
        -------
        ControlOutcome
            ``(u, tau_dot, V, d, z_e, nominal, filter)``.
        """
        ze = self.path(tau)
        V, grad, u_ze = self._evaluate(x, ze)
        d = self.level(x, ze)
        tau_dot = self.governor.rate(V, d, tau)
        filt = self.filter
        if filt is None:
            if self._box is not None:  # the explicit law in the box (already there inside the capped tube)
                u_ze = np.clip(u_ze, *self._box)
            return ControlOutcome(u_ze, tau_dot, V, d, ze, None, None)
        if nu is None:
            if self.nominal is None:
                nu = u_ze
            else:
                nu, code, detail = self._nominal(t, x, u_ze)
                if code is not None:
                    u_fb = filt.fallback_input(u_ze)  # in the box, with bounds
                    out = FilterOutcome(u_fb, "fallback", False, True, detail, code, 0.0, 0.0, _NAN, None)
                    return ControlOutcome(u_fb, tau_dot, V, d, ze, nu, out)
        if self._nu_box is None:
            out = filt.filter_prepared(x, nu, V, grad, u_ze, self.floor_relaxation(V, d))
            return _new(ControlOutcome, (out[0], tau_dot, V, d, ze, nu, out))
        nu_box = self._saturate(nu)
        out = filt.filter_prepared(x, nu_box, V, grad, u_ze, self.floor_relaxation(V, d))
        if nu_box is not nu and out.status == "unchanged":  # the saturated nominal, not the nominal itself
            out = out._replace(status="modified")
        return _new(ControlOutcome, (out[0], tau_dot, V, d, ze, nu, out))

    def _saturate(self, nu: np.ndarray) -> np.ndarray:
        """``nu`` clipped to the box of a controller designed for a period (``nu`` itself when inside).

        Why (Concepts, "Sampled data", item 5): the QP's answer to a nominal far outside the box is its
        part along the CLF row, which moves by up to ``|nu|`` times the row's turn from one sample to the
        next; held over a period, that swung the input back and forth at every sample.
        Inside the box this changes nothing (the QP's answer is the clipped nominal whenever the row is
        inactive), and the constraints, hence the guarantee, are the same.
        """
        lo, hi = self._nu_box_lists
        for v, a, b in zip(nu.tolist(), lo, hi, strict=False):
            if not a <= v <= b:
                assert self._nu_box is not None
                return np.clip(nu, *self._nu_box)
        return nu

    def floor_relaxation(self, V: float, d: float) -> float:
        """How much the filter's CLF row is loosened at ``(V, d)``: ``floor_rate (phi d - V)`` inside
        ``V < phi d``, else 0 (see ``floor`` in the class docstring; none without obstacles, d = inf)."""
        relax = self._floor * d - V
        return self._floor_rate * relax if 0.0 < relax < math.inf else 0.0

    def _control_held(self, t: float, x: np.ndarray, tau: float, nu: np.ndarray | None = None):
        """:meth:`control` of a controller designed for its period (``dt=h``): the continuous step, the
        check of the held interval (a failed filtered input falls back, ``"hold_check_failed"``) and the
        discrete governor; ``tau_dot = (tau_{k+1} - tau_k) / h`` is the rate to hold over the period."""
        out = PathFollowingController.control(self, t, x, tau, nu)
        assert self._design is not None
        fallback = None if self.filter is None else self.filter.fallback_input  # bounds are hard limits
        return self._design.finish(self.governor, self.level, x, tau, out, fallback)

    def for_period(self, dt: float) -> PathFollowingController:
        """A copy designed for the sampling period ``dt`` [s] (zero-order hold): safe between samples.

        Same system, path, obstacles, certificate weights, bounds, nominal,
        solver and options; the certificate of a linear plant comes from the
        DARE of its ZOH model, the safe level covers the motion between
        samples, and the governor steps in discrete time (Concepts, "Sampled
        data").  Every sampled runner uses it for a controller built with
        ``dt=None``.
        """
        return self.replace(dt=positive("dt", dt))

    def replace(self, **changes) -> PathFollowingController:
        """A new controller with the arguments this one was built with, except ``changes``.

        Like :func:`dataclasses.replace`: ``ctrl.replace(bounds=(lb, ub), dt=0.05)``
        builds ``PathFollowingController(...)`` again from the constructor's
        arguments as they were given, with those names changed, so everything
        derived from them (the sampled design, the bounded level, the filter) is
        built anew and checked as at construction.  The original is not changed;
        the objects it was given (system, path, obstacles, certificate, nominal)
        are shared, not copied.  An unknown name raises
        :class:`~mininav.InvalidArgumentError` naming it.
        """
        unknown = sorted(set(changes) - set(self._init_args))
        if unknown:
            raise InvalidArgumentError(
                f"replace() got unknown argument(s) {', '.join(unknown)}; PathFollowingController "
                f"takes {', '.join(self._init_args)}"
            )
        kwargs = dict(self._init_args)
        kwargs.update(changes)
        return PathFollowingController(**kwargs)

    def step(self, t: float, x, tau: float, nu=None) -> tuple[np.ndarray, float, StepInfo]:
        """One control step at time ``t`` [s], state ``x`` and path parameter ``tau``.

        Parameters
        ----------
        t : float
            Time [s].
        x : array (n,)
            The state.
        tau : float
            The path parameter, ``>= 0``.
        nu : array (m,), optional
            An external action (an RL agent's, an MPC's, a teleoperator's) to
            filter in place of the nominal for this call.  It needs a QP:
            with ``solver=None`` it raises.

        Returns
        -------
        u : ndarray (m,)
            The input to apply.
        tau_dot : float
            The governor's rate (eq. 19), to integrate ``tau``.
        info : StepInfo
            Status, whether the row is active, slack, solve time, fallback and
            its reason, ``V``, ``d``.
        """
        x = as_vector("x", x, self._n)
        if type(tau) is not float or not 0.0 <= tau < _INF:  # the common case, checked inline
            tau = check_tau(tau)
        if type(t) is not float or not _isfinite(t):
            t = check_time(t)
        if nu is not None:
            if self.filter is None:
                raise InvalidArgumentError(
                    "nu needs a QP: an external action is filtered by the QP, and this controller has "
                    "solver=None (the explicit law); give solver= (e.g. 'osqp')"
                )
            nu = as_vector("nu", nu, self._m)
        u, tau_dot, V, d, ze, nominal, out = self.control(t, x, tau, nu)
        if out is None:
            return u, tau_dot, StepInfo.explicit(V, d, tau, tau_dot, ze)
        # StepInfo.from_outcome, inline (a classmethod call and a re-packing less on the hot path).
        _, status, active, fallback, reason, code, solve_time, slack, residual, iterations = out
        info = StepInfo(
            status, active, fallback, reason, code, self.solver, solve_time, slack, residual, iterations,
            V, d, tau, tau_dot, ze, nominal,
        )  # fmt: skip
        return u, tau_dot, info

    def step_batch(self, t: float, X, Tau, Nu=None):
        """:meth:`step` for N states at once, through the same path; one row per robot.

        Parameters
        ----------
        t : float
            Time [s], shared by the rows.
        X : array (N, n)
            The states.
        Tau : array (N,) or float
            The path parameters, in ``[0, 2T]``.
        Nu : array (N, m), optional
            External actions to filter in place of the nominal (needs a QP).

        Returns
        -------
        U : ndarray (N, m)
        Tau_dot : ndarray (N,)
        info : mininav.control_batch.BatchStepInfo
            The fields of :class:`~mininav.StepInfo` as arrays, and ``vectorized``.

        Notes
        -----
        Row by row the answers are those of :meth:`step` (to rounding, 1e-12 in
        the tests).  The reference, the certificate (``evaluate_batch``), the
        safe level (``level.batch``), the governor, the floor relaxation, a
        batched nominal (``nominal_batched=True``) and the closed-form filter
        (with or without bounds) run as array expressions, and so do the hold
        check and the discrete governor of a linear plant designed for its
        period (``dt=``); a per-state nominal, another backend or a slack loop
        the per-state code for that stage, and a nonlinear plant designed for
        its period loops :meth:`control` row by row.  ``info.vectorized`` says
        whether everything ran vectorized.
        """
        from .control_batch import step_batch

        return step_batch(self, t, X, Tau, Nu)

    def tube(self, x, tau: float) -> tuple[float, float]:
        """``(V, d)`` at the state and path parameter: the state is in the safe tube iff ``V <= d``."""
        x = as_vector("x", x, self._n)
        ze = self.path(check_tau(tau))
        return self._evaluate(x, ze)[0], self.level(x, ze)

    def __repr__(self) -> str:
        return (
            f"PathFollowingController(system={self.system.name}, solver={self.solver!r}, "
            f"c={self.c}, nominal={'explicit law' if self.nominal is None else 'user'})"
        )
