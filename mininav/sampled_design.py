"""The sampled-data design of :class:`~mininav.PathFollowingController` (``dt=h``).

What changes when the controller is designed for a zero-order hold of period ``h``:

1. **The certificate** (linear plants): the DARE pair of the ZOH model
   (:class:`~mininav.model.discrete.DiscreteQuadraticCertificate`), so that
   ``V`` decreases from sample to sample under the held explicit law.
2. **The safe level** includes the motion between samples
   (:class:`~mininav.safety.SampledDataLevel`): the held interval's ellipse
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

from .errors import HoldMarginWarning, InvalidArgumentError
from .filter.rows import reason_text
from .info import ControlOutcome, FilterOutcome
from .model.certificates.quadratic import QuadraticCertificate
from .model.discrete import DiscreteQuadraticCertificate, HoldModel, hold_margin_table, tube_speed_bound
from .model.systems import LinearSystem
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
    """

    def __init__(self, system, path, obstacles, certificate, h: float, safe_level="exact") -> None:
        self.h = h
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
        elif self.speed is not None and len(obstacles):
            _, pts = path.sample(0.02)
            r_max = float(np.max(obstacles.distance(pts))) + 0.1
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
        if len(self.obstacles) == 0:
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
        evaluate = self.certificate.evaluate
        x_ex = self.hold.next_state(x, u_ze)
        V_ex = evaluate(x_ex, ze)[0] if x_ex is not None else V
        cap = V - sigma * (V - V_ex)
        if V <= d:
            cap = min(cap, d)
        cap = max(cap, floor * d)
        du = u - u_ze
        lam = 1.0
        quad = None  # V_ze(x_{k+1}) = c0 + c1 lam + c2 lam^2 along u_ze + lam du
        if isinstance(self.certificate, DiscreteQuadraticCertificate) and x_ex is not None:
            P = self.certificate.P
            a = x_ex - self.certificate.Ex @ ze
            b = self.certificate.Bd @ du
            quad = float(a @ P @ a), 2.0 * float(a @ P @ b), float(b @ P @ b)  # exact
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
                lam *= 1.0 - 1e-9 if isinstance(self.certificate, DiscreteQuadraticCertificate) else 0.9
        detail = None
        if quad is not None and lam < 1.0:
            detail = (
                f"V at the next sample {sum(quad):.3g} > {cap:.3g}; only lam <= {lam:.2g} of the way "
                "from the explicit law meets the decrease"
            )
        for _ in range(4):
            if lam <= 1e-3:
                break
            uc = u if lam == 1.0 else u_ze + lam * du  # the filter's own input, when it passes
            X = self.hold.states(x, uc)
            if X is None:
                detail = "the held interval could not be integrated"
            else:
                Vn = evaluate(X[-1], ze)[0]
                clr = self.hold.clearance(self.obstacles, X, uc)
                if not math.isfinite(Vn) or Vn > cap + 1e-12 * max(1.0, V):
                    detail = f"V at the next sample {Vn:.3g} > {cap:.3g}"
                elif not clr > 0.0:
                    detail = f"clearance along the hold {clr:.3g} <= 0"
                else:
                    return uc, X[-1], None
            lam *= 0.5
        return None, None, detail or "no input between the explicit law and the filtered one passed"

    def finish(
        self, governor, level, x, tau: float, out: ControlOutcome, fallback_input=None
    ) -> ControlOutcome:
        """The continuous step ``out`` made a step of the period: the hold check, the discrete governor.

        ``fallback_input(u_ze)`` is the filter's fallback (the explicit law clipped to the bounds): the
        hold check moves a failed input toward it, and falls back to it, so that bounds stay hard limits.
        """
        u, ze, V, d, filt = out.u, out.z_e, out.V, out.d, out.filter
        x_next = None
        if filt is not None and not filt.fallback:
            u_ze = self.certificate.evaluate(x, ze)[2]
            if fallback_input is not None:
                u_ze = fallback_input(u_ze)
            held, x_next, detail = self.hold_check(x, u, ze, V, d, u_ze, self.sigma, self.floor)
            if held is not None:
                if held is not u:  # moved toward the explicit law over the hold
                    filt = filt._replace(u=held, status="modified", active=True)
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
        if x_next is None:
            x_next = self.hold.next_state(x, u)
        h = self.h
        if x_next is None or not np.all(np.isfinite(x_next)):
            tau_next = tau
        else:
            path, evaluate = self.path, self.certificate.evaluate

            def margin(tc: float) -> float:
                zc = path(tc)
                return float(level(x_next, zc)) - float(evaluate(x_next, zc)[0])

            tau_next = governor.step(tau, V, d, h, margin=margin)
        return ControlOutcome(u, (tau_next - tau) / h, V, d, ze, out.nominal, filt)
