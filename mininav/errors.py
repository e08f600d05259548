"""Exception hierarchy.

Every error that mininav raises derives from :class:`MininavError` *and* from
the matching builtin, so ``except ValueError`` keeps working in users' code.
"""

from __future__ import annotations

__all__ = [
    "MininavError",
    "InvalidArgumentError",
    "InfeasibleError",
    "MapFileError",
    "SolverError",
    "SolverNotInstalledError",
    "SolverOptionError",
    "ExtraNotInstalledError",
    "MissingMethodError",
    "MininavWarning",
    "OutsideTubeWarning",
    "ChatterWarning",
    "InputChatterWarning",
    "FallbackWarning",
    "SimulationCheckWarning",
    "CertificateWarning",
    "HoldMarginWarning",
]


class MininavError(Exception):
    """Root of every error raised by mininav."""


class InvalidArgumentError(MininavError, ValueError):
    """An argument has the wrong shape, dtype, sign or value.

    The message names the argument, what was wrong, and what is accepted.
    """


class InfeasibleError(MininavError, ValueError):
    """A problem set up by the user cannot be solved as posed (for example a
    path that runs through an obstacle, or an unstabilizable pair (A, B))."""


class MapFileError(MininavError, FileNotFoundError, ValueError):
    """A map file (a ROS map YAML or the image it names) is missing; the message names the file.

    It is a ``FileNotFoundError`` (``.filename`` is the missing path) and a ``ValueError``.
    """


class SolverError(MininavError, RuntimeError):
    """A QP backend failed inside the control loop and ``strict=True`` was asked for."""


class ExtraNotInstalledError(MininavError, ImportError, ValueError):
    """An optional feature was asked for but the package behind it is not installed.

    The message names the pip extra that installs it.  It is an ``ImportError``
    (what a missing package raises) and a ``ValueError`` (bad input, by the
    convention of every mininav error).
    """


class SolverNotInstalledError(ExtraNotInstalledError):
    """A QP backend was asked for by name but its package is not installed."""


class MissingMethodError(MininavError, NotImplementedError, ValueError):
    """A user's subclass (a :class:`~mininav.Certificate`) lacks a method that is needed.

    The message names the method and what it must return.  It is a
    ``NotImplementedError`` (what the base class raises) and a ``ValueError``
    (the object handed in is bad input).
    """


class SolverOptionError(InvalidArgumentError, TypeError):
    """A backend rejected a setting of ``solver_options``; the message names the setting.

    It is a ``ValueError`` (bad input) and a ``TypeError`` (what a backend
    raises for an unknown keyword), so ``except`` clauses for either keep working.
    """


class MininavWarning(UserWarning):
    """Root of the warnings that mininav emits."""


class OutsideTubeWarning(MininavWarning):
    """The initial state lies outside the safe tube ``V <= d``.

    This is allowed (Fig. 3 of the paper starts there): the governor holds the
    reference still until the state enters the tube.
    """


class ChatterWarning(MininavWarning):
    """The continuous closed loop chattered, and part of it was simulated with a held input.

    See the ``rhs_budget`` argument of :func:`mininav.simulate`.
    """


class InputChatterWarning(ChatterWarning):
    """The sampled loop's held input reversed direction at most samples of a window: it chattered.

    The rule (:func:`mininav.sim.checks.input_chatter`): a component that reverses sign at more than
    half the samples of some 20 consecutive ones, counting only values above a tenth of its largest
    magnitude in the run.  The message names the component and the counts; :attr:`Trajectory.chatter`
    records them.  A :class:`ChatterWarning`, so one filter covers both loops.
    """


class FallbackWarning(MininavWarning):
    """Some control steps of a simulated run fell back to the explicit law.

    The message gives the count and the most frequent reason codes
    (:data:`mininav.info.REASONS`); :attr:`Trajectory.fallback_reasons` has them all.
    """


class SimulationCheckWarning(MininavWarning):
    """A simulated run broke a promise of the closed loop, or its integrator failed.

    :func:`mininav.simulate` re-checks every run: no collision between the
    output samples, ``V <= d`` once the state entered the tube, ``tau``
    monotone.  A broken promise sets ``Trajectory.success = False``; the message
    names the promise and when it broke.
    """


class CertificateWarning(MininavWarning):
    """A user's certificate failed the construction check, or was not checked, and is used anyway.

    Raised as a warning (not an error) only when the user opted out: ``certified = True``
    on the certificate's class, or ``check_certificate=False`` on the controller or filter
    (see :func:`mininav.check_certificate`).
    """


class HoldMarginWarning(MininavWarning):
    """A sampled design (``dt=``) whose margin for the motion between samples is a check, not a bound.

    The design bounds the output's travel within one hold from what the models can say about it:
    the system's :meth:`~mininav.ControlAffineSystem.hold_speeds` (a bound on ``|z'|`` over each
    grid step of the held interval) and the certificate's
    :meth:`~mininav.Certificate.output_speed_bound` (a bound on ``|z'|`` over a sublevel set).
    Without them it falls back to a finite-difference speed times 1.5 and to a safe level with no
    travel margin.  Warned once, when the design is built; the message names what is missing.
    """
