"""The sampled-data design of :class:`~mininav.PathFollowingController` (``dt=h``).

What changes when the controller is designed for a zero-order hold of period ``h``:

1. **The certificate** (linear plants): the DARE pair of the ZOH model
   (:class:`~mininav.model.discrete.DiscreteQuadraticCertificate`), so that
   ``V`` decreases from sample to sample under the held explicit law.
2. **The safe level** includes the motion between samples
   (:class:`~mininav.core.safety.SampledDataLevel`): the held interval's ellipse
   for linear plants, a Lipschitz margin on the output's travel for the
   unicycles.
3. **The governor steps in discrete time**, with eq. (19) at the end of the
   step (backward Euler): ``tau_{k+1} - tau_k <= h c (d_h - V)`` at the
   predicted next state and the new reference, so that
   ``V_{s(tau_{k+1})}(x_{k+1}) <= d_h(s(tau_{k+1}))`` with a margin to spare
   (:meth:`~mininav.Governor.step`).
4. **The filter's answer is checked over the held interval**
   (:meth:`SampledDesign.hold_check`): the clearance along the whole interval
   and the decrease of ``V`` at the next sample (``z_e`` fixed).  A failure
   falls back to the explicit law, with the reason code ``"hold_check_failed"``.
5. **With bounds, the nominal is saturated to the box** before the filter
   (:class:`~mininav.PathFollowingController`), so that the QP's answer does
   not swing with the CLF row from sample to sample.

The Concepts page ("Sampled data") states the guarantee and its assumptions.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import HoldMarginWarning, InvalidArgumentError
from ..filter.rows import reason_text
from ..info import ControlOutcome, FilterOutcome
from ..model.certificates.quadratic import QuadraticCertificate
from ..model.discrete import DiscreteQuadraticCertificate, HoldModel, hold_margin_table, tube_speed_bound
from ..model.systems import LinearSystem
from .safety import SampledDataLevel

__all__ = ["SampledDesign"]


class SampledDesign:
    """The parts of a controller designed for the period ``h`` (see the module docstring).

    Parameters
    ----------
    system, path, obstacles
        The controller's.
    certificate : Certificate
        The continuous pair the design starts from (its weights for a linear plant).
    h : float
        The period [s].
    safe_level : str or callable
        Only ``"exact"`` (the default) is designed for a period; a callable is used as given.
    sensor : ObstacleSensor, optional
        For obstacles that move: ``obstacles`` is its view (``sensor.live``); the governor's test at
        the next sample reads the wider set (``sensor.widen()``), and an input that is not clear of
        their reach falls back to the explicit law, else to holding the robot still or braking
        (:meth:`~mininav.ControlAffineSystem.rest_input`, :meth:`~mininav.ControlAffineSystem.braking`;
        Concepts, "A world that moves").
    """

    def __init__(
        self, system, path, obstacles, certificate, h: float, safe_level="exact", sensor=None
    ) -> None:
        self.h = h
        #: The view of obstacles that move (:class:`~mininav.core.moving.ObstacleSensor`), or None.
        self.sensor = sensor
        #: The input box ``(lb, ub)`` (set by the controller), for the braking manoeuvre; None: no box.
        self.box: tuple | None = None
        #: The filter's sigma and the controller's floor (set by the controller once its filter is built).
        self.sigma = 0.5
        self.floor = 0.0
        self.system = system
        self.obstacles = obstacles
        self.path = path
        self.hold = HoldModel(system, h)
        linear = isinstance(system, LinearSystem)
        if linear and type(certificate) in (QuadraticCertificate, DiscreteQuadraticCertificate):
            if not (isinstance(certificate, DiscreteQuadraticCertificate) and certificate.h == h):
                Q = system.Q if certificate.Q is None else certificate.Q
                R = system.R if certificate.R is None else certificate.R
                certificate = DiscreteQuadraticCertificate(system, h, Q=Q, R=R)
            self.speed = None
        else:
            self.speed = tube_speed_bound(certificate)
        self.certificate = certificate
        if callable(safe_level) and not isinstance(safe_level, str):
            self.level = safe_level
            self._warn_unbounded(level_margin=True)
            return
        if safe_level != "exact":
            raise InvalidArgumentError(
                f"dt= designs the safe level for the period: safe_level must be 'exact' or a callable, "
                f"got {safe_level!r}"
            )
        try:
            probe = certificate.radial_level(1.0)
        except NotImplementedError:
            probe = None
        if probe is None:
            raise InvalidArgumentError(
                "dt= needs a certificate with radial_level(r) (a level that needs only the obstacles' "
                f"distance); {type(certificate).__name__} has none"
            )
        table = None
        if isinstance(certificate, DiscreteQuadraticCertificate):
            pass  # its radial level already covers the held interval (the ellipse of M(t))
        elif self.speed is not None and (len(obstacles) or sensor is not None):
            _, pts = path.sample(0.02)
            dist = np.asarray(obstacles.distance(pts), dtype=float) if len(obstacles) else np.zeros(1)
            r_max = float(np.max(np.where(np.isfinite(dist), dist, 0.0))) + 0.1
            if sensor is not None:  # obstacles that move come and go: tabulate far beyond today's
                r_max += 10.0
            table = hold_margin_table(certificate.radial_level, self.speed, h, r_max)
        radial = (
            certificate.hold_radial_level
            if isinstance(certificate, DiscreteQuadraticCertificate)
            else certificate.radial_level
        )
        self.level = SampledDataLevel(radial, obstacles, h, table)
        discrete = isinstance(certificate, DiscreteQuadraticCertificate)
        self._warn_unbounded(level_margin=discrete or table is not None)

    def _warn_unbounded(self, level_margin: bool) -> None:
        """Warn once, at construction, when the margin for the motion between samples is a check, not a bound.

        The capabilities it probes: the system's ``hold_speeds`` (the hold check's clearance) and, for
        the safe level, the certificate's ``output_speed_bound`` (``level_margin`` says whether the
        level has its margin).
        """
        if len(self.obstacles) == 0 and self.sensor is None:
            return
        missing = []
        if not self.hold.speed_bounded:
            missing.append(
                f"{type(self.system).__name__} has no hold_speeds, so the clearance along each hold uses a "
                "finite-difference speed times 1.5"
            )
        if not level_margin:
            missing.append(
                f"{type(self.certificate).__name__} has no output_speed_bound, so the safe level has no "
                "margin for the output's travel within a hold"
            )
        if missing:
            warnings.warn(
                "dt=: the margin for the motion between samples is a check, not a bound: "
                + "; ".join(missing)
                + " (implement the method to make it a bound; see the sampled-data tutorial)",
                HoldMarginWarning,
                stacklevel=4,
            )

    def hold_check(self, x, u, ze, V: float, d: float, u_ze, sigma: float, floor: float):
        """``(u, x_next, detail)``: the held input that keeps the interval safe, or ``u = None``.

        The filtered ``u`` is accepted when, over the held interval from ``x``:

        * the clearance over ``[t_k, t_k + h]`` (:meth:`HoldModel.clearance`) is positive;
        * ``V_ze(x_{k+1}) <= V - sigma (V - V_ze(x_{k+1}^ex))`` (at least a fraction
          ``sigma`` of the explicit law's own one-step decrease), or
          ``V_ze(x_{k+1}) <= floor d`` (the controller's floor near the reference);
        * inside the tube (``V <= d``), ``V_ze(x_{k+1}) <= d``, so that ``tau_k``
          passes the governor's test at the next sample.

        When it is not, the input is moved toward the explicit law,
        ``u_ze + lam (u - u_ze)``: for a linear plant ``V_ze(x_{k+1})`` is a
        convex quadratic in ``lam``, and the largest ``lam`` in ``[0, 1]`` that
        meets the decrease is its root; then ``lam`` is halved until the
        clearance holds.  ``lam = 0`` (the explicit law) is the fallback.
        """
        cert, hold = self.certificate, self.hold
        evaluate = cert.evaluate
        discrete = isinstance(cert, DiscreteQuadraticCertificate)
        value = cert.value_unchecked if discrete else (lambda xs, zs: evaluate(xs, zs)[0])
        x_ex = hold.next_state(x, u_ze)
        V_ex = value(x_ex, ze) if x_ex is not None else V
        cap = V - sigma * (V - V_ex)
        if V <= d:
            cap = min(cap, d)
        cap = max(cap, floor * d)
        du = u - u_ze
        lam = 1.0
        quad = None  # V_ze(x_{k+1}) = c0 + c1 lam + c2 lam^2 along u_ze + lam du
        if discrete and x_ex is not None:
            P = cert.P
            a = x_ex - cert.Ex.dot(ze)
            b = cert.Bd.dot(du)
            aP, bP = a.dot(P), b.dot(P)  # (a @ P) @ a and the rest: the same products as @, bit for bit
            quad = float(aP.dot(a)), 2.0 * float(aP.dot(b)), float(bP.dot(b))  # exact
        elif x_ex is not None:
            X1 = self.hold.states(x, u)
            if X1 is not None:
                V1 = evaluate(X1[-1], ze)[0]
                if V1 <= cap and self.hold.clearance(self.obstacles, X1, u) > 0.0:
                    return u, X1[-1], None
                xh = self.hold.next_state(x, u_ze + 0.5 * du)
                if xh is not None and math.isfinite(V1):  # fitted through lam = 0, 1/2, 1
                    Vh = evaluate(xh, ze)[0]
                    quad = V_ex, 4.0 * Vh - 3.0 * V_ex - V1, 2.0 * (V1 + V_ex - 2.0 * Vh)
        if quad is not None:
            c0, c1, c2 = quad
            if c0 + c1 + c2 > cap and c2 > 0.0:  # the largest lam in [0, 1] with V(lam) <= cap
                disc = c1 * c1 - 4.0 * c2 * (c0 - cap)
                lam = max(0.0, min(1.0, (-c1 + math.sqrt(max(disc, 0.0))) / (2.0 * c2)))
                lam *= 1.0 - 1e-9 if discrete else 0.9
        # The reason of the last failure, as (text function, its numbers): written out only on failure.
        detail: tuple | None = None
        if quad is not None and lam < 1.0:
            detail = (_decrease_detail, (sum(quad), cap, lam))
        obstacles = self.obstacles
        d0 = None  # dist(h(x)), shared by the candidates' end bounds
        for _ in range(4):
            if lam <= 1e-3:
                break
            uc = u if lam == 1.0 else u_ze + lam * du  # the filter's own input, when it passes
            if hold.linear:  # the two ends first: a positive end bound passes what the grid would
                x1 = hold.next_state(x, uc)
                Vn = value(x1, ze)
                if math.isfinite(Vn) and Vn <= cap + 1e-12 * max(1.0, V):
                    if d0 is None and len(obstacles):
                        d0 = float(obstacles.distance(self.system.h(x)))
                    ends = None if x1 is None else hold.end_clearance(obstacles, x, x1, uc, d0)
                    if ends is not None and ends > 0.0:
                        return uc, x1, None
            X = hold.states(x, uc)
            if X is None:
                detail = (_text, ("the held interval could not be integrated",))
            else:
                Vn = value(X[-1], ze)
                clr = hold.clearance(obstacles, X, uc)
                if not math.isfinite(Vn) or Vn > cap + 1e-12 * max(1.0, V):
                    detail = (_above_detail, (Vn, cap))
                elif not clr > 0.0:
                    detail = (_clearance_detail, (clr,))
                else:
                    return uc, X[-1], None
            lam *= 0.5
        return None, None, _NO_INPUT if detail is None else detail[0](*detail[1])

    def finish(
        self, governor, level, x, tau: float, out: ControlOutcome, fallback_input=None, law=None
    ) -> ControlOutcome:
        """The continuous step ``out`` made a step of the period: the hold check, the discrete governor.

        ``fallback_input(u_ze)`` is the filter's fallback (the explicit law clipped to the bounds): the
        hold check moves a failed input toward it, and falls back to it, so that bounds stay hard limits.
        ``law``: the certificate's explicit law ``u_ze(x)`` when the caller has it (else evaluated here).
        """
        u, ze, V, d, filt = out.u, out.z_e, out.V, out.d, out.filter
        x_next = None
        checked = filt is not None and not filt.fallback  # the filter's own answer: check it over the hold
        u_ze = None
        if checked or self.sensor is not None:  # the explicit law, in the box: what a failed input becomes
            u_ze = self.certificate.evaluate(x, ze)[2] if law is None else law
            if fallback_input is not None:
                u_ze = fallback_input(u_ze)
        if filt is not None and not filt.fallback:
            assert u_ze is not None
            held, x_next, detail = self.hold_check(x, u, ze, V, d, u_ze, self.sigma, self.floor)
            if held is not None:
                if held is not u:  # moved toward the explicit law over the hold (filt._replace, cheaper)
                    filt = tuple.__new__(FilterOutcome, (held, "modified", True, *filt[3:]))
                u = held
            else:
                u, x_next = u_ze, None
                reason = reason_text("hold_check_failed", detail=detail)
                filt = FilterOutcome(
                    u_ze,
                    "fallback",
                    False,
                    True,
                    reason,
                    "hold_check_failed",
                    filt.solve_time,
                    0.0,
                    math.nan,
                    filt.iterations,
                )
        if self.sensor is not None:  # obstacles that move: clear of their reach, or brake, or rest
            u, filt, x_next = self._passive(x, u, filt, x_next, u_ze)
        if x_next is None:
            x_next = self.hold.next_state(x, u)
        h = self.h
        if self.sensor is not None:
            self.sensor.widen()  # the next sample's obstacles lie inside swept(t_k, 2h)
        if x_next is None or not np.isfinite(x_next).all():
            tau_next = tau
        else:
            margin = self._margin(level, x_next, ze)

            tau_next = governor.step(tau, V, d, h, margin=margin, bound=_rung_bound(level, ze))
        return ControlOutcome(u, (tau_next - tau) / h, V, d, ze, out.nominal, filt)

    def _margin(self, level, x_next: np.ndarray, ze: np.ndarray):
        """The governor's test at the predicted state: ``margin(tau) = d_h(s(tau)) - V_{s(tau)}(x_{k+1})``.

        Where the level depends on the reference alone
        (:attr:`~mininav.core.safety.SafeLevel.reference_only`), in plain floats: the path's point
        (:meth:`~mininav.Path.point`), the level there (:meth:`~mininav.core.safety.SafeLevel.at_reference`)
        and ``V`` expanded about ``z_e`` (:meth:`~mininav.Certificate.values_near`), without the array
        calls' overhead; otherwise through ``level(x, z)`` and ``evaluate``.
        """
        if getattr(level, "reference_only", False):
            point, at, value = self.path.point, level.at_reference, self.certificate.values_near(x_next, ze)

            def margin(tc: float) -> float:
                z = point(tc)
                return at(z) - value(z)

            return margin
        path, evaluate = self.path, self.certificate.evaluate

        def margin_arrays(tc: float) -> float:
            zc = path(tc)
            return float(level(x_next, zc)) - float(evaluate(x_next, zc)[0])

        return margin_arrays

    def _passive(self, x, u, filt, x_next, u_ex):
        """Among obstacles that move: ``u`` when it is clear of their reach, else the explicit law ``u_ex``
        when it is, else the system's rest input or its braking manoeuvre (Concepts, "A world that
        moves").  Returns ``(u, filter outcome, x_next or None)``.

        An input is clear when its held interval keeps a positive clearance from every point the
        obstacles can reach during it (``x_next`` given: the hold check showed it) and, for a system
        that cannot stop at once (no rest input at the next state), when braking from the next state
        (:meth:`~mininav.ControlAffineSystem.braking`) stays clear of their reach until it is at rest.
        Braking is applied only as the rest of a manoeuvre that an earlier sample showed clear.
        """
        passed = self._clear(x, u, x_next)
        if passed is not None:
            return u, filt, passed
        if not np.array_equal(u_ex, u):  # (the explicit law itself failed above)
            passed = self._clear(x, u_ex, None)
            if passed is not None:
                return (
                    u_ex,
                    self._fallback(
                        u_ex, filt, "the filtered input's hold or braking meets the obstacles' reach"
                    ),
                    passed,
                )
        system = self.system
        rest = system.rest_input(x)
        if rest is not None:
            return (
                rest,
                self._fallback(
                    rest, filt, "the held interval meets the obstacles' reach; the robot holds still"
                ),
                None,
            )
        lb, ub = self.box if self.box is not None else (None, None)
        brake = system.braking(x, self.h, lb, ub)
        if brake is None:  # nothing known to stop it: the input stays, and the run will say so
            return u, filt, None
        return (
            brake[0],
            self._fallback(brake[0], filt, "the obstacles' reach is near; the robot brakes"),
            None,
        )

    def _clear(self, x, u, x_next):
        """``x_next`` when ``u`` is clear of the moving obstacles' reach (see :meth:`_passive`), else None."""
        hold, system, sensor = self.hold, self.system, self.sensor
        if x_next is None:
            X = hold.states(x, u)
            if X is None or not hold.clearance(self.obstacles, X, u) > 0.0:
                return None
            x_next = X[-1]
        if system.rest_input(x_next) is not None:
            return x_next
        lb, ub = self.box if self.box is not None else (None, None)
        brake = system.braking(x_next, self.h, lb, ub)
        if brake is None:
            return None
        _, outputs, duration = brake
        reach = sensor.reach(self.h + duration)
        return x_next if _polyline_clearance(reach, outputs) > 0.0 else None

    @staticmethod
    def _fallback(u, filt, detail: str) -> FilterOutcome:
        reason = reason_text("hold_check_failed", detail=detail)
        solve_time = 0.0 if filt is None else filt.solve_time
        code = "hold_check_failed"
        return FilterOutcome(u, "fallback", False, True, reason, code, solve_time, 0.0, math.nan, None)

    # ------------------------------------------------------------------ N rows
    @property
    def batchable(self) -> bool:
        """True when :meth:`hold_check_batch` and :meth:`finish_batch` run as array expressions: a linear
        plant with the DARE pair (its held interval is exact linear algebra, ``V`` at the next sample a
        quadratic in the step toward the explicit law), among static obstacles.  Otherwise
        :meth:`~mininav.PathFollowingController.step_batch` loops the per-state step."""
        if self.sensor is not None:  # obstacles that move: the per-state step's passive fallbacks
            return False
        return self.hold.linear and isinstance(self.certificate, DiscreteQuadraticCertificate)

    def hold_check_batch(self, X, U, Ze, V, D, Uze, rows, distance=None):
        """:meth:`hold_check` on the rows ``rows`` (bool (N,)), row by row the same steps.

        A linear plant with the DARE pair (a :attr:`batchable` design) moves a failed input toward the
        explicit law by the exact root of its quadratic; a nonlinear plant first tries the filter's
        own input, then the root of the quadratic fitted through the steps 0, 1/2 and 1, as
        :meth:`hold_check` does.  The held intervals are judged by :meth:`clearance_rows`, against
        the design's obstacles, or with ``distance(Z, k)`` (the distances of the outputs ``Z``
        (k, ..., p) of the rows ``k``, indices into ``X``, each to its own obstacles: robots that
        each see obstacles of their own, a fleet's, :class:`~mininav.core.fleet_step.FleetStep`).

        Returns ``(U_held, X_next, ok, moved, detail)``: ``ok`` where an input passed, ``moved`` where
        it is not the filter's own (a step toward the explicit law), ``detail`` where none passed.
        Rows not in ``rows`` are left as they are (``ok`` False, ``X_next`` NaN).
        """
        cert, hold, sigma, floor = self.certificate, self.hold, self.sigma, self.floor

        def clear(x0, S, U_, k):
            return self.clearance_rows(x0, S, U_, k, distance)

        N = len(X)
        Uh = U.copy()
        Xn = np.full(X.shape, np.nan)
        ok = np.zeros(N, dtype=bool)
        moved = np.zeros(N, dtype=bool)
        detail = np.full(N, None, dtype=object)
        idx = np.flatnonzero(rows)
        if not len(idx):
            return Uh, Xn, ok, moved, detail
        discrete = isinstance(cert, DiscreteQuadraticCertificate)
        if discrete:
            value = lambda X_, Z_: cert.evaluate_batch(X_, Z_)[0]  # noqa: E731
        else:
            value = getattr(cert, "value_batch", None) or (lambda X_, Z_: cert.evaluate_batch(X_, Z_)[0])
        x, u, ze, v, d, uze = X[idx], U[idx], Ze[idx], V[idx], D[idx], Uze[idx]
        x_ex = hold.next_state_batch(x, uze)
        ex_ok = np.all(np.isfinite(x_ex), axis=1)
        V_ex = value(x_ex, ze)
        if not discrete:  # a failed hold: V_ze(x_ex) is V itself (hold_check)
            V_ex = np.where(ex_ok, V_ex, v)
        cap = v - sigma * (v - V_ex)
        cap = np.where(v <= d, _pmin(cap, d), cap)
        with np.errstate(invalid="ignore"):
            cap = _pmax(cap, floor * d)
        du = u - uze
        pending = np.ones(len(idx), dtype=bool)
        if discrete:  # V_ze(x_{k+1}) = c0 + c1 lam + c2 lam^2 along u_ze + lam du, exactly
            a = x_ex - ze @ cert.Ex.T
            b = du @ cert.Bd.T
            Pa, Pb = a @ cert.P.T, b @ cert.P.T
            c0, c1, c2 = (a * Pa).sum(axis=1), 2.0 * (a * Pb).sum(axis=1), (b * Pb).sum(axis=1)
            fit, shrink = np.ones(len(idx), dtype=bool), 1.0 - 1e-9
        else:  # the filter's own input first, then the quadratic through lam = 0, 1/2, 1
            S1 = hold.states_batch(x, u)
            V1 = value(S1[:, -1], ze)
            tried = ex_ok & np.all(np.isfinite(S1[:, -1]), axis=1)
            with np.errstate(invalid="ignore"):
                first = tried & (V1 <= cap)
            if first.any():
                f = np.flatnonzero(first)
                first[f] = clear(x[f], S1[f], u[f], idx[f]) > 0.0
            g = idx[first]
            ok[g], Xn[g] = True, S1[first, -1]
            pending &= ~first
            xh = hold.next_state_batch(x, uze + 0.5 * du)
            Vh = value(xh, ze)
            fit = tried & np.isfinite(V1) & np.all(np.isfinite(xh), axis=1)
            c0, c1, c2 = V_ex, 4.0 * Vh - 3.0 * V_ex - V1, 2.0 * (V1 + V_ex - 2.0 * Vh)
            shrink = 0.9
        lam = np.ones(len(idx))
        with np.errstate(invalid="ignore", divide="ignore"):
            cut = fit & (c0 + c1 + c2 > cap) & (c2 > 0.0)
            disc = c1 * c1 - 4.0 * c2 * (c0 - cap)
            root = (-c1 + np.sqrt(_pmax(disc, 0.0))) / (2.0 * c2)
        root = _pmax(np.zeros_like(root), _pmin(np.ones_like(root), root))
        lam = np.where(cut, root * shrink, lam)
        # The last reason per row, as (kind, value), written out only for the rows that fail.
        kind = np.where(fit & (lam < 1.0), 1, 0)
        value_at = np.where(fit & (lam < 1.0), c0 + c1 + c2, np.nan)
        lam0 = lam.copy()
        limit = cap + 1e-12 * _pmax(np.ones_like(v), v)
        for _ in range(4):
            pending &= ~(lam <= 1e-3)
            p = np.flatnonzero(pending)
            if not len(p):
                break
            lp = lam[p]
            uc = np.where((lp == 1.0)[:, None], u[p], uze[p] + lp[:, None] * du[p])
            S = hold.states_batch(x[p], uc)
            # a linear plant's hold is never "not integrated" (hold_check: its Vn is above the cap)
            held = np.ones(len(p), dtype=bool) if hold.linear else np.all(np.isfinite(S), axis=(1, 2))
            Vn = value(S[:, -1], ze[p])
            clr = clear(x[p], S, uc, idx[p])
            with np.errstate(invalid="ignore"):
                high = held & (~np.isfinite(Vn) | (Vn > limit[p]))
            blocked = held & ~high & ~(clr > 0.0)
            good = held & ~high & ~blocked
            kind[p[~held]], value_at[p[~held]] = 4, np.nan
            kind[p[high]], value_at[p[high]] = 2, Vn[high]
            kind[p[blocked]], value_at[p[blocked]] = 3, clr[blocked]
            g = p[good]
            Uh[idx[g]] = uc[good]
            Xn[idx[g]] = S[good, -1]
            ok[idx[g]] = True
            moved[idx[g]] = lp[good] != 1.0
            pending[g] = False
            lam[p] *= 0.5
        texts = {
            0: lambda i: _NO_INPUT,
            1: lambda i: _decrease_detail(value_at[i], cap[i], lam0[i]),
            2: lambda i: _above_detail(value_at[i], cap[i]),
            3: lambda i: _clearance_detail(value_at[i]),
            4: lambda i: _text("the held interval could not be integrated"),
        }
        for i in np.flatnonzero(~ok[idx]):
            detail[idx[i]] = texts[int(kind[i])](i)
        return Uh, Xn, ok, moved, detail

    def clearance_rows(self, x0, S, U, rows=None, distance=None) -> np.ndarray:
        """Per held interval ``S`` (k, J + 1, n) from ``x0`` under ``U``, a clearance whose sign is that of
        :meth:`HoldModel.clearance` (``-inf`` where the hold is not finite): the bound from its two
        ends first (:meth:`HoldModel.end_clearance`: where positive, the grid's is too), the grid's
        (:meth:`HoldModel.clearance_from`) where that does not pass.

        ``distance(Z, rows)``: the distances of the outputs ``Z`` (k, ..., p), row ``j`` to the
        obstacles of ``rows[j]`` (a fleet's robots, each its own cell); default the design's
        obstacles for every row.
        """
        hold, system = self.hold, self.system
        k = len(S)
        if distance is None:
            obstacles = self.obstacles
            if len(obstacles) == 0:
                return np.full(k, np.inf)

            def distance(Z, _rows):
                flat = Z.reshape(-1, Z.shape[-1])
                return np.asarray(obstacles.distance(flat), dtype=float).reshape(Z.shape[:-1])

        idx = np.arange(k) if rows is None else np.asarray(rows)
        clr = np.full(k, -np.inf)
        fin = np.flatnonzero(np.all(np.isfinite(S), axis=(1, 2)))  # a failed hold is never clear
        if not len(fin):
            return clr
        x0, S, U = x0[fin], S[fin], U[fin]
        L = hold.end_speeds_batch(x0, S[:, -1], U)
        if L is not None:  # the two ends first: the grid only where their bound does not pass
            ends = distance(
                system.h_batch(np.concatenate((x0, S[:, -1]))).reshape(2, len(fin), -1).swapaxes(0, 1),
                idx[fin],
            )
            clr[fin] = 0.5 * (ends[:, 0] + ends[:, 1] - L * hold.h)
        grid = np.flatnonzero(~(clr[fin] > 0.0))
        if len(grid):
            J1, n = S.shape[1], S.shape[2]
            Z = system.h_batch(S[grid].reshape(-1, n)).reshape(len(grid), J1, -1)
            clr[fin[grid]] = hold.clearance_from(distance(Z, idx[fin][grid]), S[grid], U[grid])
        return clr

    def finish_batch(
        self, governor, level, X, Tau, U, V, D, Ze, Uze, checked, fallback_box=None
    ) -> FinishBatch:
        """:meth:`finish` over N rows of a :attr:`batchable` design.

        Parameters
        ----------
        X, Tau, U, V, D, Ze, Uze
            The continuous step per row: states, path parameters, inputs, ``V``, ``d``, ``z_e`` and the
            certificate's explicit law (unclipped).
        checked : ndarray (N,) of bool
            The rows whose input is the filter's answer (no fallback): the hold check runs on them.
        fallback_box : (lb, ub), optional
            The filter's bounds: the explicit law the hold check moves toward is clipped to them.
        """
        hold, h, path, evaluate = self.hold, self.h, self.path, self.certificate.evaluate_batch
        uze = Uze if fallback_box is None else np.clip(Uze, *fallback_box)
        Uh, Xn, ok, moved, detail = self.hold_check_batch(X, U, Ze, V, D, uze, checked)
        failed = checked & ~ok
        U_out = np.where(failed[:, None], uze, Uh)
        todo = ~ok
        if todo.any():
            Xn[todo] = hold.next_state_batch(X[todo], U_out[todo])
        finite = np.all(np.isfinite(Xn), axis=1)

        value = getattr(self.certificate, "value_batch", None) or (lambda X_, Z_: evaluate(X_, Z_)[0])

        def margin(rows, tc):
            Zc = path(tc)
            Xr = Xn[rows]
            return np.asarray(level.batch(Xr, Zc), dtype=float) - value(Xr, Zc)

        if self.sensor is not None:
            self.sensor.widen()  # the next sample's obstacles lie inside swept(t_k, 2h)
        tau_next = governor.step_batch(Tau, np.where(finite, V, np.nan), D, h, margin, _rung_bound(level, Ze))
        reasons = np.full(len(X), None, dtype=object)
        for i in np.flatnonzero(failed):
            reasons[i] = reason_text("hold_check_failed", detail=detail[i])
        return FinishBatch(U_out, (tau_next - Tau) / h, moved, failed, reasons)


class FinishBatch:
    """What :meth:`SampledDesign.finish_batch` changes: the inputs, ``tau_dot``, and which rows the hold
    check moved (``moved``: status ``"modified"``, active) or failed (``failed``, with ``detail`` per row)."""

    __slots__ = ("U", "tau_dot", "moved", "failed", "detail")

    def __init__(self, U, tau_dot, moved, failed, detail) -> None:
        self.U, self.tau_dot, self.moved, self.failed, self.detail = U, tau_dot, moved, failed, detail


_NO_INPUT = "no input between the explicit law and the filtered one passed"


def _rung_bound(level, Ze):
    """The discrete governor's ``bound`` (:meth:`~mininav.Governor.step`), which skips the rungs that must
    fail: the level's constant box cap (a float, at no cost), else its ``upper_along(Ze)``, else None."""
    cap = getattr(level, "constant_cap", None)
    if cap is not None:
        return cap
    probe = getattr(level, "upper_along", None)
    return probe(Ze) if callable(probe) else None


def _text(text: str) -> str:
    return text


def _decrease_detail(value, cap, lam) -> str:
    return (
        f"V at the next sample {value:.3g} > {cap:.3g}; only lam <= {lam:.2g} of the way "
        "from the explicit law meets the decrease"
    )


def _above_detail(value, cap) -> str:
    return f"V at the next sample {value:.3g} > {cap:.3g}"


def _clearance_detail(value) -> str:
    return f"clearance along the hold {value:.3g} <= 0"


def _pmax(a, b):
    """Python's ``max(a, b)`` per element: ``b`` only where ``b > a`` (NaN never wins)."""
    return np.where(b > a, b, a)


def _pmin(a, b):
    """Python's ``min(a, b)`` per element: ``b`` only where ``b < a``."""
    return np.where(b < a, b, a)


#: The spacing [m] of the points at which a braking manoeuvre's outputs are checked.
BRAKE_SPACING = 0.02


def _polyline_clearance(obstacles, points: np.ndarray) -> float:
    """A lower bound on the clearance of the polyline through ``points`` (M, p): its points every
    :data:`BRAKE_SPACING` at most, less half the spacing (the distance is 1-Lipschitz)."""
    if len(obstacles) == 0:
        return math.inf
    pts = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, int(math.ceil(float(np.linalg.norm(b - a)) / BRAKE_SPACING)))
        pts.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    P = np.vstack(pts)
    spacing = max(
        [float(np.linalg.norm(b - a)) for a, b in zip(points[:-1], points[1:], strict=True)] + [0.0]
    )
    step = spacing / max(1, int(math.ceil(spacing / BRAKE_SPACING))) if spacing > 0 else 0.0
    return float(np.min(np.asarray(obstacles.distance(P), dtype=float))) - 0.5 * step
