"""QP backends, one module each, in a registry filled by guarded imports.

A backend whose package is missing is left out of :func:`available_solvers`;
asking for it raises :class:`SolverNotInstalledError` naming the pip extra
that installs it.  Names:

* ``"closed-form"`` - exact: the half-space projection, or with bounds (and a slack) the
  one-row-plus-box QP by its active sets;
* ``"osqp"`` - native persistent OSQP workspace;
* ``"clarabel"`` - native Clarabel, updated in place;
* ``"daqp"`` - DAQP, when installed;
* ``"qpsolvers:<name>"`` - any solver that qpsolvers has installed.
"""

from __future__ import annotations

from ..errors import InvalidArgumentError, SolverNotInstalledError
from .base import Backend, BackendResult
from .closed_form import ClosedFormBackend, project_halfspace

__all__ = [
    "Backend",
    "BackendResult",
    "available_solvers",
    "make_backend",
    "register_backend",
    "unregister_backend",
    "project_halfspace",
]

_REGISTRY: dict[str, type[Backend]] = {"closed-form": ClosedFormBackend}

#: The pip extra that installs each optional backend.
EXTRAS = {
    "osqp": "pip install osqp",
    "clarabel": "pip install clarabel",
    "daqp": "pip install 'mininav[daqp]'",
    "qpsolvers": "pip install qpsolvers",
}

try:
    from .osqp_backend import OSQPBackend

    _REGISTRY["osqp"] = OSQPBackend
except ImportError:  # pragma: no cover - osqp is a core dependency
    pass

try:
    from .clarabel_backend import ClarabelBackend

    _REGISTRY["clarabel"] = ClarabelBackend
except ImportError:  # pragma: no cover
    pass

try:
    from .daqp_backend import DAQPBackend

    _REGISTRY["daqp"] = DAQPBackend
except ImportError:
    pass

try:
    from .qpsolvers_backend import QpSolversBackend, qpsolvers_names
except ImportError:  # pragma: no cover
    QpSolversBackend = None  # type: ignore[assignment,misc]

    def qpsolvers_names() -> list[str]:
        return []


def register_backend(name: str, cls: type[Backend]) -> None:
    """Add a user's backend class under ``name`` (it must subclass :class:`Backend`)."""
    if not (isinstance(cls, type) and issubclass(cls, Backend)):
        raise InvalidArgumentError(f"cls must be a subclass of mininav.solvers.Backend, got {cls!r}")
    _REGISTRY[str(name)] = cls


def unregister_backend(name: str) -> None:
    """Remove the backend registered under ``name`` (for example by :func:`register_backend`).

    Raises :class:`InvalidArgumentError` if no backend has that name.
    """
    if _REGISTRY.pop(str(name), None) is None:
        registered = ", ".join(_REGISTRY)
        raise InvalidArgumentError(f"no backend is registered under {name!r}; registered: {registered}")


def available_solvers() -> list[str]:
    """The backend names usable here: native ones, then ``qpsolvers:<name>`` for each installed one."""
    return list(_REGISTRY) + [f"qpsolvers:{n}" for n in qpsolvers_names()]


def make_backend(name: str, P, n_rows: int, lb=None, ub=None, **options) -> Backend:
    """Instantiate the backend called ``name`` for a QP structure (see :class:`Backend`)."""
    if not isinstance(name, str):
        raise InvalidArgumentError(f"solver must be a string, got {type(name).__name__}")
    if name.startswith("qpsolvers:"):
        inner = name.split(":", 1)[1]
        if QpSolversBackend is None:
            raise SolverNotInstalledError(f"solver={name!r} needs qpsolvers: {EXTRAS['qpsolvers']}")
        if inner not in qpsolvers_names():
            raise SolverNotInstalledError(
                f"solver={name!r}: qpsolvers has no installed solver {inner!r}; installed: "
                f"{', '.join(qpsolvers_names()) or 'none'} (pip install 'qpsolvers[{inner}]' adds it)"
            )
        return QpSolversBackend(P, n_rows, lb, ub, solver=inner, **options)
    cls = _REGISTRY.get(name)
    if cls is None:
        if name in EXTRAS:
            raise SolverNotInstalledError(f"solver={name!r} is not installed: {EXTRAS[name]}")
        raise InvalidArgumentError(
            f"solver must be one of {', '.join(repr(s) for s in available_solvers())} or None, got {name!r}"
        )
    return cls(P, n_rows, lb, ub, **options)
