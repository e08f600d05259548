"""The interface of a Lyapunov pair (Assumption 2), and the default pair of each shipped system.

A certificate gives, for a reference output ``z_e``:

* ``V_ze(x)`` and its analytic gradient;
* the explicit law ``u_ze(x)`` with ``<grad V, f(x, u_ze(x))> <= -alpha3(V)`` (eq. 8);
* the decay ``alpha3`` (a K-infinity function of V);
* the projection ``eta_ze(q) = min V_ze`` over the states whose output is
  ``q`` (eqs. 25, 27, 29), from which the safe level ``d`` is built.
"""

from __future__ import annotations

import copy

import numpy as np

from ..._validation import as_vector, in_range
from ...errors import MissingMethodError
from ..systems import ControlAffineSystem

__all__ = ["Certificate"]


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
        False by default: a user's pair is *checked, not trusted*.  The
        controller and the filter check it at construction
        (:func:`mininav.check_certificate`: shapes, the gradient against
        finite differences, the decrease (8) along the explicit law, the safe
        level's methods) and raise :class:`~mininav.InvalidArgumentError` on a
        failure.  Set ``certified = True`` on your class when you have a
        proof: the structural checks still raise, the numeric ones then only
        warn (:class:`~mininav.CertificateWarning`).  The shipped pairs set it
        from their maths (the extended unicycle's printed law is not certified,
        NOTES E5, and may not serve the QP filter).
    quadratic_form : ndarray or None
        ``S`` when ``eta_ze(q) = (q - ze)' S (q - ze)`` exactly.
    decay_fraction : float or None
        The ``sigma`` in ``(0, 1]`` of the decay ``alpha3 = sigma * (-<grad V, f(x, u_ze(x))>)`` that a
        QP filter built on this pair demands when it is given no ``sigma`` of its own; None (the
        default): the filter's :data:`~mininav.filter.qp.DEFAULT_SIGMA`.  Any ``sigma`` in
        ``(0, 1]`` keeps the row feasible (the explicit law meets it).  A pair from
        :func:`mininav.tune` carries the fraction it was tuned with
        (:meth:`with_decay_fraction`), so ``certificate=tn.certificate, c=tn.c`` rebuilds the tuned
        loop.
    """

    system: ControlAffineSystem | None = None
    certified: bool = False  # the default for user subclasses: checked, not trusted
    quadratic_form: np.ndarray | None = None
    decay_fraction: float | None = None

    def with_decay_fraction(self, sigma: float | None):
        """A shallow copy of this pair with :attr:`decay_fraction` set to ``sigma`` (None: unset).

        The copy's decay is ``alpha3 = sigma * (-<grad V, f(x, u_ze(x))>)``, which the explicit law
        meets by eq. (8); ``V``, its gradient and the law are this pair's.

        Raises :class:`~mininav.InvalidArgumentError` unless ``sigma`` is None or in ``(0, 1]``.
        """
        out = copy.copy(self)
        out.decay_fraction = None if sigma is None else in_range("sigma", sigma, 0.0, 1.0)
        return out

    def evaluate(self, x: np.ndarray, ze: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Return ``(V_ze(x), grad_x V_ze(x), u_ze(x))`` in one pass."""
        raise _missing(self, "evaluate(x, ze)", "(V, grad_V, u_ze): V a float, grad_V (n,), u_ze (m,)")

    def evaluate_batch(self, X: np.ndarray, Ze: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`evaluate` over the rows of ``X`` (N, n) and ``Ze`` (N, p): ``(N,)``, ``(N, n)``, ``(N, m)``.

        The default loops :meth:`evaluate`; the shipped pairs vectorize the same maths.
        """
        out = [self.evaluate(x, ze) for x, ze in zip(X, Ze, strict=True)]
        if not out:
            sys_ = self.system
            n = X.shape[1]
            m = sys_.m if sys_ is not None else 0
            return np.zeros(0), np.zeros((0, n)), np.zeros((0, m))
        return (
            np.array([o[0] for o in out], dtype=float),
            np.array([o[1] for o in out], dtype=float),
            np.array([o[2] for o in out], dtype=float),
        )

    def alpha3_batch(self, V: np.ndarray) -> np.ndarray:
        """:meth:`alpha3` over an array of values (the default loops it)."""
        return np.array([self.alpha3(float(v)) for v in np.asarray(V, dtype=float)], dtype=float)

    def _checked(self, x, ze) -> tuple[np.ndarray, np.ndarray]:
        """``x`` and ``ze`` as finite vectors of the certified system's sizes."""
        sys_ = self.system
        return (
            as_vector("x", x, None if sys_ is None else sys_.n),
            as_vector("ze", ze, None if sys_ is None else sys_.p),
        )

    def value(self, x, ze) -> float:
        """``V_ze(x)`` (Assumption 2)."""
        return self.evaluate(*self._checked(x, ze))[0]

    def values_near(self, x: np.ndarray, ze: np.ndarray):
        """``V_z(x)`` (Assumption 2) at the fixed state ``x`` as a function of references ``z`` near ``ze``.

        Returns ``f(z) -> float`` for ``z`` a tuple of Python floats (:meth:`~mininav.Path.point`):
        the discrete governor's test along the path evaluates it many times at one predicted state
        (:meth:`~mininav.core.sampled.SampledDesign.finish`).  No argument checks.  The default calls
        :meth:`evaluate`; the quadratic pair expands ``V`` about ``ze`` in plain floats.
        """
        evaluate = self.evaluate
        return lambda z: float(evaluate(x, np.array(z, dtype=float))[0])

    def gradient(self, x, ze) -> np.ndarray:
        """``grad_x V_ze(x)``, shape ``(n,)``."""
        return self.evaluate(*self._checked(x, ze))[1]

    def law(self, x, ze) -> np.ndarray:
        """The explicit law ``u_ze(x)``, shape ``(m,)`` (eq. 17)."""
        return self.evaluate(*self._checked(x, ze))[2]

    def alpha3(self, V: float) -> float:
        """The certified decay ``alpha3(V)`` of eq. (8)."""
        raise _missing(self, "alpha3(V)", "a float, the decay of eq. (8) (needed by alpha3='certificate')")

    def eta(self, q: np.ndarray, ze: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The projection ``eta_ze`` at output points ``q`` (shape ``(k, p)``) for state ``x``."""
        raise _missing(self, "eta(q, ze, x)", "an array (k,) of min V at the outputs q (or radial_level)")

    def eta_lipschitz(self, rho: np.ndarray) -> np.ndarray:
        """An upper bound on ``|grad_q eta_ze(q)|`` over ``|q - ze| <= rho``."""
        raise _missing(self, "eta_lipschitz(rho)", "a bound on |grad_q eta| over |q - ze| <= rho (with eta)")

    def box_level(self, ze: np.ndarray | None, lb: np.ndarray, ub: np.ndarray) -> float | None:
        """The largest level ``d`` with ``lb <= u_ze(x) <= ub`` on all of ``{V_ze(x) <= d}``, or None.

        With input bounds the controller caps its safe level by this
        (:class:`~mininav.core.safety.BoxCappedLevel`): inside the capped tube the
        explicit law is in the box, so the bounded QP is feasible and its
        fallback honours the bounds.  None (the default): unknown.  With
        ``ze=None``: the level when it is the same for every ``z_e``, else None.
        """
        return None

    def radial_level(self, r):
        """``g(r) = min eta_ze(q)`` over ``|q - ze| = r`` and every state (monotone), or None."""
        return None

    def output_speed_bound(self):
        """``vbar(rho)``: a bound on the output's speed ``|z'|`` on ``{V_ze <= g(rho)}``, or None.

        ``g`` is :meth:`radial_level`; ``vbar`` must be increasing and accept arrays.  The sampled
        design (``dt=``) shrinks its safe level by the output's travel within one hold,
        ``rho + h vbar(rho) <= r`` (a Lipschitz margin, Breeden et al. 2022), so that the whole held
        interval stays clear.  None (the default): no such bound, and the design warns that its
        between-samples margin is a check, not a bound (:class:`~mininav.HoldMarginWarning`).
        The shipped unicycle pairs implement it; linear plants need none (the DARE pair's level
        covers the held interval).
        """
        return None


def _missing(cert, method: str, returns: str) -> MissingMethodError:
    """The error of a method a subclass did not implement: its name, and what it must return."""
    return MissingMethodError(
        f"{type(cert).__name__}.{method} is not implemented: a Certificate must return {returns}"
    )
