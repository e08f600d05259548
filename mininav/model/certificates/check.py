"""The construction check of a user's Lyapunov pair: checked, not trusted (Assumption 2, eq. 8).

A user's :class:`~mininav.Certificate` is a claim.  Before a controller or a
filter relies on it, :func:`check_certificate` tests the claim numerically at
a deterministic set of states near the path (a fixed seed):

1. *structure*: ``evaluate`` is implemented and returns ``(V, grad V, u)``
   with ``V`` a finite scalar, ``grad V`` of shape ``(n,)`` and ``u`` of
   shape ``(m,)``, all finite; the methods the safe level needs are there
   (:class:`~mininav.RadialLevel`: ``radial_level``; :class:`~mininav.SampledLevel`:
   ``eta`` and ``eta_lipschitz``) and return finite values of the right shape;
2. *the gradient* agrees with central finite differences of ``V`` (relative
   tolerance ``rtol_gradient``; the message names the worst component);
3. *eq. (8)*: ``<grad V, f(x, u_ze(x))> < 0`` wherever ``V > 0`` (``<= -alpha3(V)``
   when the certificate defines ``alpha3``);
4. *the level's claim*: ``V_ze(x) >= eta_ze(h(x))`` (or ``>= g(|h(x) - ze|)``
   for a radial level), without which the safe tube could reach an obstacle.

The shipped pairs (:class:`~mininav.QuadraticCertificate`,
:class:`~mininav.UnicycleCertificate`, :class:`~mininav.ExtendedUnicycleCertificate`)
are certified by their maths and skipped, as long as a subclass keeps that
maths (:func:`mininav._validation.inherits`) and the system is the one they
were built for.  How a failure is reported (:func:`enforce`):

* ``certified = False`` (the default of a user subclass): an
  :class:`~mininav.InvalidArgumentError` that names the certificate, what failed and where;
* ``certified = True`` on the subclass ("trust me"): structural failures
  still raise (they would crash later), numeric ones are a
  :class:`~mininav.CertificateWarning`;
* ``check_certificate=False`` on the controller or filter: the numeric checks
  are skipped (a :class:`~mininav.CertificateWarning` says so unless the class
  says ``certified = True``); the structural ones still run.

The check costs a few milliseconds: 50 states (ten around each of five references), ``2 n + 1``
evaluations each; ``mininav bench`` measures it on the paper's three systems.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ...errors import CertificateWarning, InvalidArgumentError
from ...geometry.path import Path
from ..systems import ControlAffineSystem
from .base import Certificate
from .quadratic import QuadraticCertificate
from .unicycle import ExtendedUnicycleCertificate, UnicycleCertificate

__all__ = ["CertificateReport", "check_certificate", "enforce", "is_shipped_certificate"]

#: The maths a shipped pair owns; a subclass that overrides any of it is checked like a user's.
_MATHS = ("evaluate", "eta", "eta_lipschitz", "radial_level", "alpha3", "box_level")


@dataclass
class CertificateReport:
    """What :func:`check_certificate` found.

    Attributes
    ----------
    certificate : Certificate
        The pair that was checked.
    structural : list of str
        Failures of the structure (methods, shapes, finiteness): always errors.
    numeric : list of str
        Failures of the gradient, of eq. (8) or of the level's claim.
    states : int
        How many states were tested.
    elapsed : float
        Wall time of the check [s].
    skipped : str or None
        Why nothing was checked (a shipped pair, certified by its maths).
    worst_gradient_error : float
        The largest relative gradient error seen (finite differences).
    worst_decrease : float
        The largest ``(<grad V, f(x, u_ze)> + alpha3) / scale`` seen; negative is good.
    """

    certificate: object
    structural: list[str] = field(default_factory=list)
    numeric: list[str] = field(default_factory=list)
    states: int = 0
    elapsed: float = 0.0
    skipped: str | None = None
    worst_gradient_error: float = 0.0
    worst_decrease: float = -math.inf

    @property
    def ok(self) -> bool:
        """True when nothing failed."""
        return not self.structural and not self.numeric

    def __bool__(self) -> bool:
        return self.ok


def _name(cert) -> str:
    return type(cert).__name__


def _fmt(v) -> str:
    return np.array2string(np.asarray(v, dtype=float), precision=4, separator=", ", suppress_small=True)


class _At:
    """``at x = [...], ze = [...]`` for a message, formatted only when a message uses it.

    Formatting the two arrays costs more than evaluating the pair: eagerly, it was half of a passing
    check's time (``mininav bench`` measures the check).
    """

    __slots__ = ("x", "ze")

    def __init__(self, x, ze):
        self.x, self.ze = x, ze

    def __str__(self) -> str:
        return f"at x = {_fmt(self.x)}, ze = {_fmt(self.ze)}"

    def __format__(self, spec: str) -> str:
        return format(str(self), spec)


def _same_system(a, b) -> bool:
    """The certificate's own system, or an equal one (same class; same A, B, C for linear systems)."""
    if a is None or a is b:
        return True
    if type(a) is not type(b):
        return False
    for k in ("A", "B", "C"):
        ma, mb = getattr(a, k, None), getattr(b, k, None)
        if (ma is None) != (mb is None):
            return False
        if ma is not None and not np.array_equal(np.asarray(ma), np.asarray(mb)):
            return False
    return True


def is_shipped_certificate(certificate, system=None) -> bool:
    """True for a shipped pair whose maths is not overridden, used on the system it was built for."""
    if system is not None and not _same_system(getattr(certificate, "system", None), system):
        return False
    return any(
        inherits_maths(certificate, cls)
        for cls in (QuadraticCertificate, UnicycleCertificate, ExtendedUnicycleCertificate)
    )


def inherits_maths(obj, cls) -> bool:
    """``obj`` is a ``cls`` and keeps every method of :data:`_MATHS` that ``cls`` defines."""
    t = type(obj)
    return isinstance(obj, cls) and all(getattr(t, n, None) is getattr(cls, n, None) for n in _MATHS)


def _implements(cert, name: str) -> bool:
    return getattr(type(cert), name, None) is not getattr(Certificate, name, None)


def _base_state(system, ze) -> np.ndarray:
    """A state whose output is ``ze``: Gauss-Newton on ``h`` from the zero state."""
    n = system.n
    x = np.zeros(n)
    for _ in range(8):
        r = system.h(x) - ze
        if float(np.max(np.abs(r), initial=0.0)) <= 1e-10:
            break
        J = np.empty((system.p, n))
        for j in range(n):
            dx = np.zeros(n)
            dx[j] = 1e-6
            J[:, j] = (system.h(x + dx) - system.h(x - dx)) / 2e-6
        step, *_ = np.linalg.lstsq(J, -r, rcond=None)
        if not np.all(np.isfinite(step)):
            break
        x = x + step
    return x


def _references(system, path, rng) -> list[np.ndarray]:
    if path is not None:
        T = float(path.length)
        return [np.asarray(path(t), dtype=float) for t in np.linspace(0.0, T, 5)]
    return [np.zeros(system.p)] + [rng.normal(size=system.p) for _ in range(3)]


def _evaluate(cert, x, ze, n, m, where, report) -> tuple[float, np.ndarray, np.ndarray] | None:
    """``evaluate(x, ze)`` with its shapes checked; None (and a structural failure) when it is wrong."""
    name = _name(cert)
    try:
        out = cert.evaluate(x, ze)
    except NotImplementedError:
        report.structural.append(
            f"{name}.evaluate(x, ze) is not implemented; it must return (V, grad V, u_ze)"
        )
        return None
    except Exception as exc:
        report.structural.append(f"{name}.evaluate raised {type(exc).__name__}: {exc} {where}")
        return None
    try:
        V, grad, u = out
    except (TypeError, ValueError):
        report.structural.append(
            f"{name}.evaluate must return a tuple (V, grad V, u_ze), got {type(out).__name__} {where}"
        )
        return None
    V_arr, grad, u = (np.asarray(a) for a in (V, grad, u))
    for label, arr, shape in (("V", V_arr, ()), ("grad V", grad, (n,)), ("u_ze", u, (m,))):
        if arr.shape != shape or arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
            want = "a scalar" if shape == () else f"shape {shape}"
            report.structural.append(
                f"{name}.evaluate: {label} must be {want}, got shape {arr.shape} ({arr.dtype}) {where}"
            )
            return None
        if not np.all(np.isfinite(arr)):
            report.structural.append(f"{name}.evaluate: {label} is not finite ({_fmt(arr)}) {where}")
            return None
    return float(V_arr), grad.astype(float), u.astype(float)


def _value(cert, x, ze) -> float:
    return float(np.asarray(cert.evaluate(x, ze)[0]))


def _alpha3(cert):
    """The certificate's decay ``alpha3(V)``, or None when it defines none."""
    if not _implements(cert, "alpha3"):
        return None
    try:
        a = float(cert.alpha3(1.0))
    except Exception:  # the extended unicycle refuses one; a user's may raise NotImplementedError
        return None
    return cert.alpha3 if math.isfinite(a) else None


def _check_level(cert, system, needs, samples, report, numeric: bool = True) -> None:
    """The methods of the safe level, their shapes, and their claim ``V_ze(x) >= eta_ze(h(x))``."""
    name = _name(cert)
    p = system.p
    if needs is None:
        radial = _implements(cert, "radial_level")
        eta = _implements(cert, "eta")
        if not (radial or eta or getattr(cert, "quadratic_form", None) is not None):
            report.structural.append(
                f"{name} implements neither eta(q, ze, x) (with eta_lipschitz(rho)) nor radial_level(r): "
                "the safe level d needs one of them (mininav.safety.make_safe_level)"
            )
            return
        needs = "radial" if radial else ("sampled" if eta else None)
    if needs == "radial":
        try:
            r = np.linspace(0.0, 2.0, 9)
            g = np.asarray(cert.radial_level(r), dtype=float)
            g1 = cert.radial_level(0.5)
        except Exception as exc:
            report.structural.append(
                f"RadialLevel needs {name}.radial_level(r), which raised {type(exc).__name__}: {exc}"
            )
            return
        if g.shape != r.shape or not np.all(np.isfinite(g)) or np.any(g < 0) or g1 is None:
            report.structural.append(
                f"{name}.radial_level(r) must return finite values >= 0 of r's shape, got {_fmt(g)} "
                f"at r = {_fmt(r)}"
            )
            return
        if np.any(np.diff(g) < -1e-12 * max(1.0, float(g.max()))):
            report.numeric.append(
                f"{name}.radial_level(r) must be non-decreasing, got {_fmt(g)} at r = {_fmt(r)}"
            )
        claim = lambda x, ze, z: float(np.asarray(cert.radial_level(float(np.linalg.norm(z - ze)))))  # noqa: E731
        label = "radial_level(|h(x) - ze|)"
    elif needs == "sampled":
        missing = [k for k in ("eta", "eta_lipschitz") if not _implements(cert, k)]
        if missing:
            report.structural.append(
                f"SampledLevel needs {name}.eta(q, ze, x) and .eta_lipschitz(rho); "
                f"{' and '.join(missing)} {'is' if len(missing) == 1 else 'are'} not implemented "
                "(or implement radial_level(r) for a RadialLevel)"
            )
            return
        x0, ze0 = samples[0][0], samples[0][1]
        q = ze0 + np.array([[0.1 * (k + 1) * (1 if j == 0 else 0) for j in range(p)] for k in range(3)])
        try:
            e = np.asarray(cert.eta(q, ze0, x0), dtype=float)
            L = np.asarray(cert.eta_lipschitz(np.array([0.1, 0.2, 0.3])), dtype=float)
        except Exception as exc:
            report.structural.append(
                f"SampledLevel needs {name}.eta and .eta_lipschitz, which raised {type(exc).__name__}: {exc}"
            )
            return
        if e.shape != (3,) or not np.all(np.isfinite(e)):
            report.structural.append(
                f"{name}.eta(q, ze, x) must return shape (k,) for q of shape (k, p), got {e.shape}"
            )
            return
        if L.shape != (3,) or not np.all(np.isfinite(L)) or np.any(L < 0):
            report.structural.append(
                f"{name}.eta_lipschitz(rho) must return finite values >= 0 of rho's shape, got {_fmt(L)}"
            )
            return
        claim = lambda x, ze, z: float(np.asarray(cert.eta(z[None, :], ze, x)).reshape(-1)[0])  # noqa: E731
        label = "eta_ze(h(x))"
    elif needs == "quadratic":
        S = np.asarray(cert.quadratic_form, dtype=float)
        claim = lambda x, ze, z: float((z - ze) @ S @ (z - ze))  # noqa: E731
        label = "(h(x) - ze)' S (h(x) - ze)"
    else:
        return
    for x, ze, V, where in samples if numeric else ():
        z = system.h(x)
        try:
            lower = claim(x, ze, z)
        except Exception as exc:
            report.structural.append(f"{label} raised {type(exc).__name__}: {exc} {where}")
            return
        if not lower <= V + 1e-9 * max(1.0, abs(V)):
            report.numeric.append(
                f"the safe level claims V_ze(x) >= {label} = {lower:.6g}, but V = {V:.6g} {where}: "
                "the tube V <= d could then reach an obstacle"
            )
            return


def check_certificate(
    certificate,
    system=None,
    path=None,
    *,
    level=None,
    seed: int = 0,
    scales=(0.05, 0.3, 1.0),
    per_scale: int = 3,
    rtol_gradient: float = 1e-4,
    numeric: bool = True,
    levels: bool = True,
    force: bool = False,
) -> CertificateReport:
    """Check a Lyapunov pair numerically (structure, gradient, eq. 8, the level's claim).

    Parameters
    ----------
    certificate : Certificate
        The pair to check.
    system : ControlAffineSystem, optional
        The system it must certify; default ``certificate.system``.
    path : Path, optional
        References ``z_e`` are taken at 5 points of it (else the origin and 3 random points).
    level : {"radial", "sampled", "quadratic", "none"}, optional
        The kind of safe level the controller uses: which
        of ``radial_level``, ``eta``/``eta_lipschitz`` or ``quadratic_form``
        must be there ("none": a user's own level, nothing).  Without it, one
        of them must be.
    seed : int
        Seed of the sampled states (the check is deterministic).
    scales : sequence of float
        Standard deviations of the state offsets around a state whose output
        is ``z_e`` (``per_scale`` states each).
    per_scale : int
        States per scale and reference.
    rtol_gradient : float
        Relative tolerance of the gradient against central finite differences.
    numeric : bool
        Run the numeric checks (gradient, eq. 8, the level's claim); False: the structure only.
    levels : bool
        Check the safe level's methods (False for the standalone filter, which has no level).
    force : bool
        Check a shipped pair too (normally skipped: certified by its maths).

    Returns
    -------
    CertificateReport
        ``report.ok`` is True when nothing failed; the messages name the
        failing check and the state.  Pass the report to :func:`enforce`
        (as the controller does) to raise or warn.
    """
    t0 = time.perf_counter()
    if isinstance(certificate, (ControlAffineSystem, Path)):
        raise InvalidArgumentError(
            f"certificate must be the pair to check, got a {type(certificate).__name__}: the order is "
            "check_certificate(certificate, system=None, path=None)"
        )
    if system is not None and not hasattr(system, "lie_derivatives"):  # the controller's test
        raise InvalidArgumentError(
            f"system must be a mininav.ControlAffineSystem (None: the certificate's own), got "
            f"{type(system).__name__}"
        )
    system = getattr(certificate, "system", None) if system is None else system
    report = CertificateReport(certificate)
    if system is None:
        report.structural.append(f"{_name(certificate)}.system is None: give the system it certifies")
        return report
    if not force and is_shipped_certificate(certificate, system):
        report.skipped = f"{_name(certificate)} is a shipped pair, certified by its maths"
        return report
    name = _name(certificate)
    n, m = system.n, system.m
    if not _implements(certificate, "evaluate"):
        report.structural.append(
            f"{name}.evaluate(x, ze) is not implemented; it must return (V, grad V, u_ze)"
        )
        return report
    if level not in (None, "radial", "sampled", "quadratic", "none"):
        raise InvalidArgumentError(
            f"level must be 'radial', 'sampled', 'quadratic', 'none' or None, got {level!r}"
        )
    needs = level
    rng = np.random.default_rng(seed)
    alpha3 = _alpha3(certificate)
    samples = []
    worst_grad = 0.0
    for ze in _references(system, path, rng):
        xb = _base_state(system, ze)
        states = [xb] + [xb + s * rng.normal(size=n) for s in scales for _ in range(per_scale)]
        if not numeric:
            states = states[:2]
        for x in states:
            where = _At(x, ze)
            out = _evaluate(certificate, x, ze, n, m, where, report)
            if out is None:
                report.elapsed = time.perf_counter() - t0
                return report
            V, grad, u = out
            report.states += 1
            samples.append((x, ze, V, where))
            if not numeric:
                continue
            # The gradient against central finite differences of V.
            fd = np.empty(n)
            try:
                for j in range(n):
                    h = 1e-6 * max(1.0, abs(x[j]))
                    xp, xm = x.copy(), x.copy()
                    xp[j] += h
                    xm[j] -= h
                    fd[j] = (_value(certificate, xp, ze) - _value(certificate, xm, ze)) / (2.0 * h)
            except Exception as exc:
                report.structural.append(f"{name}.evaluate raised {type(exc).__name__}: {exc} near {where}")
                report.elapsed = time.perf_counter() - t0
                return report
            err = np.abs(grad - fd)
            scale = max(float(np.max(np.abs(fd))), float(np.max(np.abs(grad))))
            tol = rtol_gradient * scale + 1e-7 * (1.0 + abs(V))
            rel = float(np.max(err)) / max(scale, 1e-300)
            if scale > 1e-3 * (1.0 + abs(V)):  # not at a minimum of V, where grad ~ 0
                worst_grad = max(worst_grad, rel)
            if np.any(err > tol) and not any("gradient" in s for s in report.numeric):
                j = int(np.argmax(err - tol))
                report.numeric.append(
                    f"the gradient is wrong: component {j} of grad V is {grad[j]:.6g}, central finite "
                    f"differences of V give {fd[j]:.6g} (relative error {err[j] / max(scale, 1e-300):.2g} "
                    f"> rtol {rtol_gradient:g}) {where}"
                )
            # Eq. (8): the decrease along the explicit law.
            if V <= 1e-12:
                continue
            f, g = system.f(x), system.g(x)
            Lf, lgu = float(grad @ f), float(grad @ (g @ u))
            vdot = Lf + lgu
            a3 = float(alpha3(V)) if alpha3 is not None else 0.0
            size = abs(Lf) + abs(lgu) + abs(a3)
            margin = (vdot + a3) / size if size > 0 else 0.0
            report.worst_decrease = max(report.worst_decrease, margin)
            bad = vdot > -a3 + 1e-7 * size if alpha3 is not None else not vdot < -1e-12 * size
            if bad and not any("eq. (8)" in s for s in report.numeric):
                want = f"<= -alpha3(V) = {-a3:.6g}" if alpha3 is not None else "< 0"
                report.numeric.append(
                    f"eq. (8) fails: V does not decrease along the explicit law, "
                    f"<grad V, f(x, u_ze(x))> = {vdot:+.6g} (must be {want}) {where} (V = {V:.6g})"
                )
    report.worst_gradient_error = worst_grad
    if levels and needs != "none":
        _check_level(certificate, system, needs, samples, report, numeric)
    report.elapsed = time.perf_counter() - t0
    return report


def _vouched(cert) -> bool:
    """The user says ``certified = True``: on their class, not merely inherited from a shipped pair
    whose maths they overrode (that flag speaks for the shipped maths only)."""
    shipped = (QuadraticCertificate, UnicycleCertificate, ExtendedUnicycleCertificate)
    for klass in type(cert).__mro__:
        if klass in shipped:
            return False
        if "certified" in klass.__dict__:
            return bool(klass.__dict__["certified"])
    return bool(getattr(cert, "certified", False))


def enforce(report: CertificateReport, owner: str, *, check: bool = True) -> None:
    """Raise or warn on a report, by the certificate's ``certified`` and the owner's ``check_certificate``.

    Structural failures always raise :class:`~mininav.InvalidArgumentError`.
    Numeric failures raise too, unless the certificate's class says
    ``certified = True`` or ``check=False`` was given: then they are a
    :class:`~mininav.CertificateWarning`.
    """
    if report.skipped is not None:
        return
    cert = report.certificate
    name = _name(cert)
    if report.structural:
        raise InvalidArgumentError(f"certificate {name} cannot serve {owner}: {report.structural[0]}")
    trusted = _vouched(cert)
    if not check:  # the numeric checks did not run (check_certificate(..., numeric=False))
        if not trusted:
            warnings.warn(
                f"certificate {name} is used by {owner} unchecked (check_certificate=False): the safety "
                "guarantee rests on your proof of eq. (8); "
                "mininav.check_certificate(certificate, system, path) checks it",
                CertificateWarning,
                stacklevel=4,
            )
        return
    if not report.numeric:
        return
    detail = "; ".join(report.numeric)
    if trusted:
        warnings.warn(
            f"certificate {name} says certified = True, but the construction check of {owner} "
            f"found: {detail}",
            CertificateWarning,
            stacklevel=4,
        )
        return
    raise InvalidArgumentError(
        f"certificate {name} failed the construction check of {owner} (mininav.check_certificate): {detail}. "
        "Fix the pair; or, if you have a proof, set certified = True on its class (a warning then) "
        "or pass check_certificate=False"
    )
