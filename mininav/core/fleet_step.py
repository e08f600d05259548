"""A fleet's sample as one array step: N robots of one design, each on its own path and in its own cell.

Robots among robots (:mod:`mininav.sim.fleet`) each step their own
:class:`~mininav.PathFollowingController`, built with ``obstacles = static | fleet.cell(i)``.
When the controllers share one design (:meth:`~mininav.PathFollowingController.same_design`: they
differ only in their paths, their cells and their nominals' paths), :class:`FleetStep` computes
the sample of every robot at once, with the stages' batched maths:

* the references ``s_i(tau_i)`` (:class:`~mininav.geometry.path.PathStack`), the certificate
  (``evaluate_batch``), the sampled-data level from each robot's own cell
  (:meth:`~mininav.Fleet.cell_distance`, the margin table per row, :class:`~mininav.core.safety.TableRows`,
  and the box cap);
* the nominal (the pursuit or path nominal toward each robot's own carrot, or the explicit law),
  saturated to the box, and the closed-form filter of Remark 5
  (:func:`~mininav.filter.batch.filter_batch_prepared`);
* the hold check of the held interval (the design's own
  :meth:`~mininav.core.sampled.SampledDesign.hold_check_batch`, each row against its robot's cell,
  on the system's closed-form hold, ``hold_states_batch``), the passive check of a
  system that rests anywhere (``rest_input_batch``) and the discrete governor of eq. (19)
  (:meth:`~mininav.Governor.step_batch`, each row on its own path).

Every row whose step leaves that common road (a nominal that fails its check, a filter that falls
back, a hold check that finds no input, a state with no rest input) is stepped by its own
controller, :meth:`~mininav.PathFollowingController.control`, so the answers are those of the
per-robot loop, row by row, to rounding (``tests/test_fleet_step.py``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidArgumentError
from ..filter.batch import filter_batch_prepared, vectorizes
from ..geometry.path import PathStack
from .moving import moving_parts, static_part
from .path_nominal import PathNominal, PurePursuit
from .safety import BoxCappedLevel, SampledDataLevel, TableRows

__all__ = ["FleetStep", "FleetOutcome"]

_NOMINAL_FIELDS = {
    PurePursuit: ("lookahead", "speed", "turn_rate", "speed_gain", "turn_gain"),
    PathNominal: ("lookahead",),
}


class FleetOutcome:
    """One fleet sample: per robot the input, ``tau_dot``, ``V``, ``d``, the filter's status, whether it
    fell back and its code (None unless it did), and which rows their own controllers stepped."""

    __slots__ = ("U", "tau_dot", "V", "d", "status", "fallback", "code", "looped")

    def __init__(self, U, tau_dot, V, d, status, fallback, code, looped) -> None:
        self.U, self.tau_dot, self.V, self.d = U, tau_dot, V, d
        self.status, self.fallback, self.code, self.looped = status, fallback, code, looped


class FleetStep:
    """The sample of a fleet whose controllers share one design (see the module).

    Build it with :meth:`of`, which returns None when the controllers do not share one design or
    use a stage without batched maths (then the fleet steps robot by robot).
    """

    def __init__(self, controllers, fleet, static) -> None:
        c0 = controllers[0]
        self.controllers = controllers
        self.fleet = fleet
        self.static = static
        self.system = c0.system
        self.certificate = c0.certificate
        self.filter = c0.filter
        self.design = c0.design
        self.hold = self.design.hold
        self.h = float(c0.dt)
        self.governor = c0.governor
        self.paths = PathStack([c.path for c in controllers])
        inner = [_sampled_level(c.level) for c in controllers]
        self.tables = TableRows([lv.table for lv in inner])
        base = inner[0].base_radial
        faster = getattr(self.certificate, "radial_level_batch", None)  # the certificate's own, if it is g
        self.radial = faster if faster is not None and base == self.certificate.radial_level else base
        cap = c0.level.constant_cap if type(c0.level) is BoxCappedLevel else None
        self.cap = math.inf if cap is None else float(cap)  # no bounds: no cap
        self.rho_cap = _cap_radius(self.radial, self.cap)
        self.nominal_box = c0.nominal_box
        self.explicit_box = c0.explicit_box
        self.floor_relaxation = c0.floor_relaxation_batch
        nom = c0.nominal
        self.nominal = nom
        self.lookahead = None if nom is None else float(nom.lookahead)
        self.nominal_bounds = getattr(nom, "bounds", None) if isinstance(nom, PathNominal) else None

    @classmethod
    def of(cls, controllers, fleet) -> FleetStep | None:
        """The array step of ``controllers`` (robot ``i``'s seeing ``fleet.cell(i)``), or None."""
        ctrls = list(controllers)
        if not ctrls:
            return None
        c0 = ctrls[0]
        if not all(c is c0 or c0.same_design(c) for c in ctrls):
            return None
        design = c0.design
        if design is None or design.sensor is None:
            return None
        inner = [_sampled_level(c.level) for c in ctrls]
        if any(lv is None or lv.table is None for lv in inner):
            return None
        if type(c0.level) is BoxCappedLevel and c0.level.constant_cap is None:
            return None
        if any(len(lv.table[0]) != len(inner[0].table[0]) for lv in inner):
            return None
        if hasattr(design.certificate, "hold_radial_level") or design.hold.linear:
            return None  # the DARE pair's level and hold are not this road
        if c0.filter is not None and not vectorizes(c0.filter):
            return None
        system = c0.system
        probe = np.zeros((1, system.n))
        if system.hold_states_batch(probe, np.zeros((1, system.m)), design.hold.offsets) is None:
            return None
        if not np.all(np.isfinite(system.rest_input_batch(probe))):
            return None
        nom = c0.nominal
        if nom is not None:
            fields = _NOMINAL_FIELDS.get(type(nom))
            if fields is None:
                return None
            for c in ctrls:
                n = c.nominal
                if type(n) is not type(nom) or n.path is not c.path or n.system is not c0.system:
                    return None
                if any(getattr(n, f) != getattr(nom, f) for f in fields):
                    return None
                if isinstance(n, PathNominal) and (
                    type(n.certificate) is not type(c0.certificate)
                    or getattr(n.certificate, "gain", None) != getattr(c0.certificate, "gain", None)
                    or not _same_box(n.bounds, nom.bounds)
                ):
                    return None
            if c0.checked_nominal is None or c0.checked_nominal.strict:
                return None
        statics = []
        for i, c in enumerate(ctrls):
            moving = moving_parts(c.obstacles)
            if len(moving) != 1 or getattr(moving[0], "fleet", None) is not fleet or moving[0].index != i:
                return None
            statics.append(static_part(c.obstacles))
        if any(s is not statics[0] for s in statics):
            return None
        return cls(ctrls, fleet, statics[0])

    # ------------------------------------------------------------------ geometry
    def _distance(self, Z: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Each row's distance to its robot's obstacles: the cell's outside and the static set."""
        dist = self.fleet.cell_distance(Z, rows)
        if self.static is not None and len(self.static):
            flat = Z.reshape(-1, Z.shape[-1])
            dist = np.minimum(dist, np.asarray(self.static.distance(flat), dtype=float).reshape(dist.shape))
        return dist

    def _level(self, Ze: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``min(d_box, g(rho_i(max(dist_i(ze), 0))))`` per row (the capped sampled-data level), inf where
        no obstacle is in sight."""
        dist = self._distance(Ze, rows)
        far = dist == np.inf
        anyfar = far.any()
        r = np.where(far | (dist < 0.0), 0.0, dist) if anyfar else np.maximum(dist, 0.0)
        rho = self.tables(r, rows)
        d = np.full(len(rho), self.cap)  # g(rho) >= d_box beyond rho_cap: the cap, without g
        low = np.flatnonzero(rho < self.rho_cap)
        if len(low):
            g = np.asarray(self.radial(rho[low]), dtype=float)
            d[low] = np.where(self.cap < g, self.cap, g)
        return np.where(far, np.inf, d) if anyfar else d

    def _value(self, X: np.ndarray, Ze: np.ndarray) -> np.ndarray:
        value = getattr(self.certificate, "value_batch", None)
        if value is not None:
            return np.asarray(value(X, Ze), dtype=float)
        return np.asarray(self.certificate.evaluate_batch(X, Ze)[0], dtype=float)

    # ------------------------------------------------------------------ the sample
    def control(self, t: float, X: np.ndarray, Tau: np.ndarray) -> FleetOutcome:
        """Every robot's step at the sample ``t`` (after ``fleet.observe(t, ...)``), states ``X`` (N, n)
        and path parameters ``Tau`` (N,): :meth:`~mininav.PathFollowingController.control` row by row."""
        fleet = self.fleet
        if float(t) != fleet.t:
            raise InvalidArgumentError(
                f"the fleet holds the positions of t = {fleet.t!r}, not of t = {t!r}: call "
                "fleet.observe(t, positions) at every sample, before the robots step"
            )
        N = X.shape[0]
        rows = np.arange(N)
        Ze = self.paths(Tau)
        V, G, Uze = self.certificate.evaluate_batch(X, Ze)
        V = np.asarray(V, dtype=float).reshape(N)
        D = self._level(Ze, rows)
        odd = np.zeros(N, dtype=bool)  # the rows their own controllers step
        filt = self.filter
        if filt is None:
            U = Uze if self.explicit_box is None else np.clip(Uze, *self.explicit_box)
            status = np.full(N, "explicit", dtype=object)
            Uex = Uze  # what the passive check tries next (the law as it is)
        else:
            Nu = self._nominal(X, Uze, odd)
            box = self.nominal_box
            Nf = Nu if box is None else np.clip(Nu, *box)
            U, fi = filter_batch_prepared(filt, X, Nf, V, G, Uze, self.floor_relaxation(V, D))
            status = fi.status.astype(object)
            if box is not None:
                status[np.any(Nf != Nu, axis=1) & (status == "unchanged")] = "modified"
            odd |= fi.fallback
            Uex = Uze if filt.lb is None else np.clip(Uze, filt.lb, filt.ub)
        live = np.flatnonzero(~odd)
        Xn = np.full(X.shape, np.nan)
        if filt is None:
            ok, moved, Uh, Xl = self._clear(X[live], U[live], live)
        else:  # the design's own hold check over the rows, each against its robot's obstacles
            rows_ = np.zeros(N, dtype=bool)
            rows_[live] = True
            Uh, Xl, ok, moved, _ = self.design.hold_check_batch(
                X, U, Ze, V, D, Uex, rows_, distance=self._distance
            )
            Uh, Xl, ok, moved = Uh[live], Xl[live], ok[live], moved[live]
        rest = self.system.rest_input_batch(np.where(ok[:, None], Xl, 0.0))
        ok &= np.all(np.isfinite(rest), axis=1)
        good = live[ok]
        U = np.array(U, dtype=float)
        U[good], Xn[good] = Uh[ok], Xl[ok]
        status[live[ok & moved]] = "modified"
        odd[live[~ok]] = True
        Vg = np.where(odd, np.nan, V)  # the rows stepped on their own take no part in the array step
        Tau_next = self.governor.step_batch(
            Tau,
            Vg,
            D,
            self.h,
            self._margin(Xn),
            None if math.isinf(self.cap) else self.cap,
            self.paths.lengths,
        )
        tau_dot = (Tau_next - Tau) / self.h
        fallback = np.zeros(N, dtype=bool)
        code = np.full(N, None, dtype=object)
        for i in np.flatnonzero(odd).tolist():
            out = self.controllers[i].control(t, X[i], float(Tau[i]))
            U[i], tau_dot[i], V[i], D[i] = out.u, out.tau_dot, out.V, out.d
            f = out.filter
            status[i] = "explicit" if f is None else f.status
            fallback[i] = f is not None and f.fallback
            code[i] = f.code if fallback[i] else None
        return FleetOutcome(U, tau_dot, V, D, status, fallback, code, odd)

    def _nominal(self, X, Uze, odd):
        """The nominal per row toward each robot's own carrot (``u_ze`` without one); rows whose nominal
        fails its check (:meth:`~mininav.core.nominal.CheckedNominal.check_rows`) are marked ``odd``
        (their controllers record why)."""
        nom = self.nominal
        if nom is None:
            return np.array(Uze, dtype=float)
        Z = self.system.h_batch(X)
        carrots = self.paths(self.paths.project(Z) + self.lookahead)
        if isinstance(nom, PurePursuit):
            Nu = nom.steer(X, carrots)
        else:
            Nu = np.asarray(self.certificate.evaluate_batch(X, carrots)[2], dtype=float)
            if self.nominal_bounds is not None:
                Nu = np.clip(Nu, *self.nominal_bounds)
        Nu, codes, _ = self.controllers[0].checked_nominal.check_rows(Nu, Uze)  # the nominal's own check
        odd |= np.not_equal(codes, None)
        return Nu

    def _clear(self, x, u, rows):
        """The passive check of an input held from ``x``: its interval clear of each robot's obstacles
        (:meth:`~mininav.core.sampled.SampledDesign.clearance_rows`)."""
        S = self.hold.states_batch(x, u)
        ok = self.design.clearance_rows(x, S, u, rows, self._distance) > 0.0
        return ok, np.zeros(len(rows), dtype=bool), np.array(u, dtype=float), S[:, -1]

    def _margin(self, Xn):
        """The discrete governor's test per row (:meth:`~mininav.core.sampled.SampledDesign.finish`):
        ``d_h(s_i(tau)) - V_{s_i(tau)}(x_{k+1})`` at the predicted states ``Xn``."""
        paths, value, level = self.paths, self._value, self._level

        def margin(rows, tc):
            Zc = paths(tc, rows)
            return level(Zc, rows) - value(Xn[rows], Zc)

        return margin


def _sampled_level(level):
    """The :class:`SampledDataLevel` of a controller's level (bare, or inside a :class:`BoxCappedLevel`),
    or None for any other kind (a subclass computes its own way)."""
    if type(level) is BoxCappedLevel:
        level = level.level
    return level if type(level) is SampledDataLevel else None


def _cap_radius(radial, cap: float) -> float:
    """A radius beyond which ``radial`` (increasing) exceeds ``cap`` by a relative 1e-9, far above its
    rounding, so that the capped level there is ``cap`` itself; ``inf`` when none is found."""
    if not 0.0 < cap < np.inf:
        return np.inf
    lo, hi = 0.0, 1.0
    while float(radial(np.array([hi]))[0]) < cap:
        hi *= 2.0
        if hi > 1e6:
            return np.inf
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if float(radial(np.array([mid]))[0]) < cap:
            lo = mid
        else:
            hi = mid
    rho = hi * (1.0 + 1e-6) + 1e-12
    return rho if float(radial(np.array([rho]))[0]) > cap * (1.0 + 1e-9) else np.inf


def _same_box(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
