"""The dynamic path-following controller (eqs. 17-19) around the QP of Remark 5.

One direction, no back and forth::

    tau -> z_e = s(tau) -> V, grad V, u_ze -> d(x, z_e) -> tau' (eq. 19)
        -> nu(t, x) -> QP filter (or the explicit law) -> u, tau', StepInfo
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from .._validation import as_float_array, as_vector, check_tau, check_time, in_range, positive
from ..errors import InfeasibleError, InvalidArgumentError
from ..filter import MinimallyInvasiveFilter
from ..filter.batch import filter_batch_prepared
from ..filter.qp import decay_fraction, parse_bounds
from ..geometry import Obstacles, Path
from ..info import BatchStepInfo, ControlOutcome, FilterOutcome, StepInfo
from ..model.certificates.check import check_certificate as _check_certificate
from ..model.certificates.check import enforce as _enforce_certificate
from .governor import Governor
from .moving import ObstacleSensor, static_part
from .nominal import CheckedNominal, check_signature
from .safety import cap_to_box, level_kind, make_safe_level
from .sampled import SampledDesign

__all__ = ["BatchStepInfo", "PathFollowingController"]

_NAN = float("nan")
_INF = math.inf
_isfinite = math.isfinite
#: ``_new(ControlOutcome, (...))`` builds the named tuple in C (~0.25 us less than ``ControlOutcome(...)``).
_new = tuple.__new__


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
        How ``d`` is computed (:func:`mininav.make_safe_level`).
    alpha3, sigma, bounds, slack, rtol, time_limit, solver_options
        Passed to :class:`MinimallyInvasiveFilter` (``sigma`` defaults to the given certificate's
        :attr:`~mininav.Certificate.decay_fraction`, else 0.5).  ``bounds`` are hard
        limits: the safe level is capped
        (:class:`~mininav.core.safety.BoxCappedLevel`, the certificate's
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
            check_signature(nominal, system.n)
        if not (isinstance(strict, (bool, np.bool_)) or (isinstance(strict, str) and strict == "nominal")):
            raise InvalidArgumentError(f"strict must be True, False or 'nominal', got {strict!r}")
        #: What the controller sees of obstacles that move (None for a static set): their positions at
        #: its samples and their speed bounds (:class:`~mininav.core.moving.ObstacleSensor`).
        self.sensor: ObstacleSensor | None = None
        seen = obstacles  # what the stages read: the set itself, or the sensor's view of the moving one
        if getattr(obstacles, "moving", False):
            if dt is None:
                raise InvalidArgumentError(
                    "obstacles that move need a controller designed for its period: give dt= (the "
                    "controller reads their positions at its samples and bounds their motion over a "
                    "hold by their max_speed; Concepts, 'A world that moves')"
                )
            self.sensor = ObstacleSensor(obstacles, positive("dt", dt))
            seen = self.sensor.live
        still = static_part(obstacles)  # only what stands still can be checked against the path now
        clearance, arc, idx = (math.inf, 0.0, -1) if still is None else still.path_clearance(path)
        if clearance <= 0.0:
            assert still is not None
            raise InfeasibleError(
                f"path passes through {still.describe(idx)} at arc length {arc:.4g}: the safe level d "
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
            self._design = SampledDesign(
                system, path, seen, self.certificate, self.dt, safe_level, sensor=self.sensor
            )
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
            make_safe_level(self.certificate, seen, safe_level, points_per_circle)
            if self._design is None
            else self._design.level
        )
        # A user's certificate is checked, not trusted (mininav.check_certificate; shipped pairs skip it).
        report = _check_certificate(
            self.certificate, system, path, level=level_kind(self.level), numeric=bool(check_certificate)
        )
        _enforce_certificate(report, "PathFollowingController", check=bool(check_certificate))
        self.certificate_report = report
        self.nominal = nominal
        #: The nominal also takes N states: ``nominal(t, X)`` with X (N, n) -> (N, m) (:meth:`step_batch`).
        self.nominal_batched = bool(nominal_batched)
        #: True: solver and nominal faults raise; "nominal": nominal faults raise, solver hiccups fall back.
        self.strict: bool | str = "nominal" if isinstance(strict, str) else bool(strict)
        #: The nominal, checked (one state and N rows; None: the explicit law is the nominal).
        self.checked_nominal = (
            None if nominal is None else CheckedNominal(nominal, system.m, bool(self.strict), nominal_batched)
        )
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
            self.level = cap_to_box(
                self.level, self.certificate, self.filter.lb, self.filter.ub, path, system
            )
        elif self.filter is None and bounds is not None:
            self._box = parse_bounds(bounds, system.m)
            self.level = cap_to_box(self.level, self.certificate, *self._box, path, system)
        self._box_lists = ([], []) if self._box is None else (self._box[0].tolist(), self._box[1].tolist())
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
        # The finish of a step designed for a period (the hold check, the discrete governor), chosen here
        # once: None in continuous time.
        self._finish = None
        if self._design is not None:
            self._design.floor = self._floor
            self._design.sigma = self.filter.sigma if self.filter is not None else 1.0
            self._finish = self._finish_held
            if self.filter is not None and self.filter.lb is not None and self.filter.ub is not None:
                self._nu_box = (self.filter.lb, self.filter.ub)
                self._nu_box_lists = (self.filter.lb.tolist(), self.filter.ub.tolist())
            self._design.box = self._nu_box if self._nu_box is not None else self._box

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
        if self.sensor is not None:  # obstacles that move: their positions now, swept over the hold
            self.sensor.observe(t)
        ze = self.path(tau)
        V, grad, u_ze = self._evaluate(x, ze)
        law = u_ze  # the explicit law as the certificate gives it (the finish of a period needs it)
        d = self.level(x, ze)
        tau_dot = self.governor.rate(V, d, tau)
        filt = self.filter
        if filt is None:
            if self._box is not None:  # the explicit law in the box (already there inside the capped tube)
                u_ze = self._clipped(u_ze, self._box, self._box_lists)
            out = _new(ControlOutcome, (u_ze, tau_dot, V, d, ze, None, None))
        else:
            code = None
            if nu is None:
                if self.checked_nominal is None:
                    nu = u_ze
                else:
                    nu, code, detail = self.checked_nominal(t, x, u_ze)
            if code is not None:
                u_fb = filt.fallback_input(u_ze)  # in the box, with bounds
                fo = FilterOutcome(u_fb, "fallback", False, True, detail, code, 0.0, 0.0, _NAN, None)
                out = _new(ControlOutcome, (u_fb, tau_dot, V, d, ze, nu, fo))
            elif self._nu_box is None:
                fo = filt.filter_prepared(x, nu, V, grad, u_ze, self.floor_relaxation(V, d))
                out = _new(ControlOutcome, (fo[0], tau_dot, V, d, ze, nu, fo))
            else:
                nu_box = self._saturate(nu)
                fo = filt.filter_prepared(x, nu_box, V, grad, u_ze, self.floor_relaxation(V, d))
                if nu_box is not nu and fo.status == "unchanged":  # the saturated nominal, not the nominal
                    fo = fo._replace(status="modified")
                out = _new(ControlOutcome, (fo[0], tau_dot, V, d, ze, nu, fo))
        finish = self._finish
        return out if finish is None else finish(x, tau, out, law)

    def _saturate(self, nu: np.ndarray) -> np.ndarray:
        """``nu`` clipped to the box of a controller designed for a period (``nu`` itself when inside).

        Why (Concepts, "Sampled data", item 5): the QP's answer to a nominal far outside the box is its
        part along the CLF row, which moves by up to ``|nu|`` times the row's turn from one sample to the
        next; held over a period, that swung the input back and forth at every sample.
        Inside the box this changes nothing (the QP's answer is the clipped nominal whenever the row is
        inactive), and the constraints, hence the guarantee, are the same.
        """
        assert self._nu_box is not None
        return self._clipped(nu, self._nu_box, self._nu_box_lists)

    @staticmethod
    def _clipped(u: np.ndarray, box: tuple, lists: tuple[list, list]) -> np.ndarray:
        """``np.clip(u, *box)``, or ``u`` itself inside the box (``lists``: the box as floats)."""
        for v, a, b in zip(u.tolist(), lists[0], lists[1], strict=False):
            if not a <= v <= b:
                return np.clip(u, *box)
        return u

    def floor_relaxation(self, V: float, d: float) -> float:
        """How much the filter's CLF row is loosened at ``(V, d)``: ``floor_rate (phi d - V)`` inside
        ``V < phi d``, else 0 (see ``floor`` in the class docstring; none without obstacles, d = inf)."""
        relax = self._floor * d - V
        return self._floor_rate * relax if 0.0 < relax < math.inf else 0.0

    def _finish_held(self, x: np.ndarray, tau: float, out: ControlOutcome, law: np.ndarray) -> ControlOutcome:
        """The finish of a controller designed for its period (``dt=h``), after the continuous step ``out``:
        the check of the held interval (a failed filtered input falls back, ``"hold_check_failed"``) and the
        discrete governor; ``tau_dot = (tau_{k+1} - tau_k) / h`` is the rate to hold over the period.
        ``law`` is the certificate's explicit law at ``x`` (the continuous step computed it)."""
        assert self._design is not None
        fallback = None if self.filter is None else self.filter.fallback_input  # bounds are hard limits
        return self._design.finish(self.governor, self.level, x, tau, out, fallback, law)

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
                raise _needs_qp("nu")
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
        info : mininav.info.BatchStepInfo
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
        t, X, Tau, Nu = self._check_batch(t, X, Tau, Nu)
        return self.control_batch(t, X, Tau, Nu)

    def control_batch(self, t: float, X: np.ndarray, Tau: np.ndarray, Nu: np.ndarray | None = None):
        """:meth:`control` for N states: :meth:`step_batch` without its argument checks.

        ``X`` a finite float64 array (N, n), ``Tau`` (N,) in ``[0, 2T]``, ``Nu`` None or (N, m).
        Returns ``(U, Tau_dot, info)`` as :meth:`step_batch` does.
        """
        if self.sensor is not None:  # obstacles that move: their positions at this sample
            self.sensor.observe(t)
        design = self._design
        if design is None:
            return self._continuous_batch(t, X, Tau, Nu)[:3]
        if not design.batchable:  # a nonlinear plant's hold is an integration per robot
            return self._looped(t, X, Tau, Nu)
        U, _, info, Uze = self._continuous_batch(t, X, Tau, Nu)
        filt = self.filter
        checked = np.zeros(len(X), dtype=bool) if filt is None else ~info.fallback
        box = None if filt is None or filt.lb is None else (filt.lb, filt.ub)
        fin = design.finish_batch(
            self.governor, self.level, X, Tau, U, info.V, info.d, info.z_e, Uze, checked, box
        )  # fmt: skip
        if filt is None:
            return fin.U, fin.tau_dot, replace(info, tau_dot=fin.tau_dot)
        status, active, fallback = info.status.copy(), info.active.copy(), info.fallback.copy()
        code, reason, slack, res = (
            info.code.copy(),
            info.reason.copy(),
            info.slack.copy(),
            info.residual.copy(),
        )
        status[fin.moved], active[fin.moved] = "modified", True
        bad = fin.failed
        status[bad], active[bad], fallback[bad] = "fallback", False, True
        code[bad], reason[bad], slack[bad], res[bad] = "hold_check_failed", fin.detail[bad], 0.0, np.nan
        info = replace(
            info, status=status, active=active, fallback=fallback, code=code, reason=reason, slack=slack,
            residual=res, tau_dot=fin.tau_dot,
        )  # fmt: skip
        return fin.U, fin.tau_dot, info

    def floor_relaxation_batch(self, V: np.ndarray, D: np.ndarray) -> np.ndarray:
        """:meth:`floor_relaxation` per row."""
        with np.errstate(invalid="ignore"):
            relax = self._floor * D - V
            return np.where((relax > 0.0) & (relax < math.inf), self._floor_rate * relax, 0.0)

    def _check_batch(self, t, X, Tau, Nu):
        """:meth:`step_batch`'s arguments, checked: ``(t, X, Tau, Nu)`` as float arrays."""
        n, m = self.system.n, self.system.m
        X = as_float_array("X", X)
        if X.ndim != 2 or X.shape[1] != n:
            raise InvalidArgumentError(f"X must have shape (N, {n}), one state per row, got shape {X.shape}")
        N = X.shape[0]
        if not np.all(np.isfinite(X)):
            raise InvalidArgumentError(f"X must be finite, got a NaN or inf in row {_first_bad(X)}")
        Tau = as_float_array("Tau", Tau)
        if Tau.ndim == 0:
            Tau = np.full(N, float(Tau))
        if Tau.shape != (N,):
            raise InvalidArgumentError(f"Tau must have shape ({N},) or be a number, got shape {Tau.shape}")
        top = 2.0 * self.path.length
        if not np.all((Tau >= 0.0) & (Tau <= top)):
            raise InvalidArgumentError(f"Tau must lie in [0, 2T] = [0, {top:.4g}] and be finite")
        t = check_time(t)
        if Nu is not None:
            if self.filter is None:
                raise _needs_qp("Nu")
            Nu = as_float_array("Nu", Nu)
            if Nu.shape != (N, m):
                raise InvalidArgumentError(f"Nu must have shape ({N}, {m}), got shape {Nu.shape}")
            if not np.all(np.isfinite(Nu)):
                raise InvalidArgumentError(f"Nu must be finite, got a NaN or inf in row {_first_bad(Nu)}")
        return t, np.ascontiguousarray(X), np.ascontiguousarray(Tau), Nu

    def _looped(self, t, X, Tau, Nu):
        """:meth:`control` row by row (a controller designed for the period of a nonlinear plant)."""
        N, m = X.shape[0], self.system.m
        U, Td = np.empty((N, m)), np.empty(N)
        V, D = np.empty(N), np.empty(N)
        Ze = np.empty((N, self.system.p))
        status = np.empty(N, dtype=object)
        active, fallback = np.zeros(N, dtype=bool), np.zeros(N, dtype=bool)
        code, reason = np.full(N, None, dtype=object), np.full(N, None, dtype=object)
        st, slack, res = np.zeros(N), np.zeros(N), np.full(N, np.nan)
        nominal = None if self.filter is None else np.empty((N, m))
        for i in range(N):
            out = self.control(t, X[i], float(Tau[i]), None if Nu is None else Nu[i])
            U[i], Td[i], V[i], D[i], Ze[i] = out.u, out.tau_dot, out.V, out.d, out.z_e
            f = out.filter
            if f is None:
                status[i] = "explicit"
                continue
            if nominal is not None and out.nominal is not None:
                nominal[i] = out.nominal
            status[i], active[i], fallback[i], reason[i], code[i] = (
                f.status,
                f.active,
                f.fallback,
                f.reason,
                f.code,
            )
            st[i], slack[i], res[i] = f.solve_time, f.slack, f.residual
        return U, Td, BatchStepInfo(
            status.astype(str), active, fallback, code, reason, st, slack, res, V, D, Tau.copy(), Td, Ze,
            nominal, False,
        )  # fmt: skip

    def _continuous_batch(self, t, X, Tau, Nu):
        """The continuous-time step per row, vectorized: ``(U, Tau_dot, info, U_ze)``."""
        N = X.shape[0]
        Ze = self.path(Tau)
        V, G, Uze = self.certificate.evaluate_batch(X, Ze)
        V = np.asarray(V, dtype=float).reshape(N)
        D = np.asarray(self.level.batch(X, Ze), dtype=float).reshape(N)
        Td = self.governor.rate_batch(V, D, Tau)
        filt = self.filter
        nan = np.full(N, np.nan)
        if filt is None:
            U = np.clip(Uze, *self._box) if self._box is not None else np.array(Uze, dtype=float)
            none = np.full(N, None, dtype=object)
            info = BatchStepInfo(
                np.full(N, "explicit"), np.zeros(N, bool), np.zeros(N, bool), none, none.copy(),
                np.zeros(N), np.zeros(N), nan, V, D, Tau.copy(), Td, Ze, None, True,
            )  # fmt: skip
            return U, Td, info, Uze
        vec = True
        codes = None
        if Nu is not None:
            Nu = np.array(Nu, dtype=float)
        elif self.checked_nominal is None:
            Nu = np.array(Uze, dtype=float)
        else:
            Nu, codes, details, vec = self.checked_nominal.batch(t, X, Uze)
        box = self._nu_box  # a controller designed for a period saturates the nominal to its box (control())
        Nf = Nu if box is None else np.clip(Nu, *box)
        U, fi = filter_batch_prepared(filt, X, Nf, V, G, Uze, self.floor_relaxation_batch(V, D))
        status, active, fallback = fi.status.astype("<U9"), fi.active.copy(), fi.fallback.copy()
        if box is not None:
            status[np.any(Nf != Nu, axis=1) & (status == "unchanged")] = "modified"
        code, reason = fi.code.copy(), fi.reason.copy()
        st, slack, res = (
            np.array(fi.solve_time, float),
            np.array(fi.slack, float),
            np.array(fi.residual, float),
        )
        bad = None if codes is None else np.not_equal(codes, None)  # (one C loop, not a Python one)
        if bad is not None and bad.any():
            for i in np.flatnonzero(bad):
                U[i] = filt.fallback_input(Uze[i])
            status[bad], active[bad], fallback[bad] = "fallback", False, True
            code[bad], reason[bad] = codes[bad], details[bad]
            st[bad], slack[bad], res[bad] = 0.0, 0.0, np.nan
        info = BatchStepInfo(
            status, active, fallback, code, reason, st, slack, res, V, D, Tau.copy(), Td, Ze, Nu,
            vec and fi.vectorized,
        )  # fmt: skip
        return U, Td, info, Uze

    @property
    def arguments(self) -> dict:
        """The arguments the controller was built with, as given (a copy; :meth:`replace` builds anew
        from them)."""
        return dict(self._init_args)

    @property
    def design(self):
        """The parts of a controller designed for its period (:class:`~mininav.core.sampled.SampledDesign`:
        the hold model, the sampled-data level, the hold check), or None in continuous time."""
        return self._design

    @property
    def nominal_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The box ``(lb, ub)`` the nominal is saturated to before the filter (a controller designed for
        a period with bounds; :meth:`_saturate`), or None."""
        return self._nu_box

    @property
    def explicit_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The box the explicit law is clipped to when there is no filter (``solver=None`` with
        ``bounds``), or None."""
        return self._box

    def same_design(self, other) -> bool:
        """True when ``other`` was built with this controller's arguments except ``path``, ``obstacles``
        and ``nominal``: the same system (the object), an equal certificate (its type and attributes),
        and equal numbers and options; then the two step by the same maths on their own scenes
        (a fleet's robots, :class:`~mininav.core.fleet_step.FleetStep`)."""
        if not isinstance(other, PathFollowingController):
            return False
        mine, theirs = self._init_args, other.arguments
        for key, a in mine.items():
            if key in ("path", "obstacles", "nominal"):
                continue
            b = theirs[key]
            if a is b:
                continue
            if key == "certificate":
                if type(a) is not type(b) or not _equal_attrs(vars(a), vars(b)):
                    return False
            elif not _equal_value(a, b):
                return False
        if self.certificate is not other.certificate and (
            type(self.certificate) is not type(other.certificate)
            or not _equal_attrs(vars(self.certificate), vars(other.certificate))
        ):
            return False
        return True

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


def _equal_value(a, b) -> bool:
    """``a == b`` for the constructor's numbers, strings, tuples and arrays (arrays element by element)."""
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_equal_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and bool(np.array_equal(a, b))
    if isinstance(a, (bool, int, float, str, type(None))) and isinstance(
        b, (bool, int, float, str, type(None))
    ):
        return type(a) is type(b) and a == b
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_equal_value(a[k], b[k]) for k in a)
    return a is b


def _equal_attrs(a: dict, b: dict) -> bool:
    """Two objects' attributes equal (:func:`_equal_value`), ignoring their caches (names with ``_``)."""
    keys = {k for k in a if not k.startswith("_")}
    if keys != {k for k in b if not k.startswith("_")}:
        return False
    return all((type(a[k]) is type(b[k]) and k == "system") or _equal_value(a[k], b[k]) for k in keys)


def _first_bad(A) -> int:
    A = A.reshape(len(A), -1)
    return int(np.flatnonzero(~np.all(np.isfinite(A), axis=1))[0])


def _needs_qp(name: str) -> InvalidArgumentError:
    """The error of an external action given to a controller without a QP (``solver=None``)."""
    return InvalidArgumentError(
        f"{name} needs a QP: an external action is filtered by the QP, and this controller has "
        "solver=None (the explicit law); give solver= (e.g. 'osqp')"
    )
