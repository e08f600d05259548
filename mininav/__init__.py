"""mininav: make a controller safe in a cluttered environment, with Lyapunov guarantees.

Implements the path-following controller with a reference governor and a
safe tube of sublevel sets (eqs. 17-19 of the paper), and the minimally
invasive QP of its Remark 5 that wraps any nominal controller.
"""

from __future__ import annotations

from . import scenarios
from ._aliases import install as _install_aliases
from .core import Governor, PathFollowingController, PathNominal, PurePursuit, VelocityPursuit
from .core.safety import QuadraticLevel, RadialLevel, SafeLevel, SampledLevel, make_safe_level
from .errors import (
    CertificateWarning,
    ChatterWarning,
    ExtraNotInstalledError,
    FallbackWarning,
    HoldMarginWarning,
    InfeasibleError,
    InputChatterWarning,
    InvalidArgumentError,
    MapFileError,
    MininavError,
    MininavWarning,
    MissingMethodError,
    OutsideTubeWarning,
    SimulationCheckWarning,
    SolverError,
    SolverNotInstalledError,
    SolverOptionError,
)
from .filter import MinimallyInvasiveFilter
from .filter import batch as batch  # mn.batch.filter_batch, right after `import mininav as mn`
from .geometry import (
    Circles,
    Fleet,
    HalfPlanes,
    Inflated,
    MovingCircles,
    Obstacles,
    OccupancyGrid,
    Path,
    PointCloud,
    Polygons,
    Union,
    plan_path,
    read_sdf_world,
)
from .info import QuadraticProgram, StepInfo
from .model import (
    Certificate,
    CertificateReport,
    ControlAffineSystem,
    DoubleIntegrator,
    ExtendedUnicycle,
    ExtendedUnicycleCertificate,
    LinearSystem,
    QuadraticCertificate,
    Unicycle,
    UnicycleCertificate,
    check_certificate,
    default_certificate,
)
from .sim import BatchTrajectory, Trajectory, simulate, simulate_batch
from .solvers import available_solvers

_install_aliases()

#: The tools reachable from the package root, loaded on first use (``import mininav`` loads none of
#: mininav.tools): the name -> the module that defines it.
_LAZY = {"sweep": "mininav.tools.sweep", "tune": "mininav.tools.tune", "TuneResult": "mininav.tools.tune"}


def __getattr__(name: str):
    """``mn.sweep``, ``mn.tune`` and ``mn.TuneResult``: imported from mininav.tools when first asked for."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mininav' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__version__ = "0.2.0"

__all__ = [
    "Certificate",
    "CertificateReport",
    "CertificateWarning",
    "ChatterWarning",
    "Circles",
    "ControlAffineSystem",
    "DoubleIntegrator",
    "ExtendedUnicycle",
    "ExtendedUnicycleCertificate",
    "FallbackWarning",
    "Fleet",
    "Governor",
    "HalfPlanes",
    "HoldMarginWarning",
    "Inflated",
    "InfeasibleError",
    "InputChatterWarning",
    "InvalidArgumentError",
    "MapFileError",
    "LinearSystem",
    "MinimallyInvasiveFilter",
    "MininavError",
    "MininavWarning",
    "MovingCircles",
    "Obstacles",
    "OccupancyGrid",
    "OutsideTubeWarning",
    "Path",
    "PointCloud",
    "Polygons",
    "PathFollowingController",
    "PathNominal",
    "PurePursuit",
    "VelocityPursuit",
    "QuadraticCertificate",
    "QuadraticLevel",
    "QuadraticProgram",
    "RadialLevel",
    "SafeLevel",
    "SampledLevel",
    "SimulationCheckWarning",
    "SolverError",
    "SolverNotInstalledError",
    "SolverOptionError",
    "ExtraNotInstalledError",
    "MissingMethodError",
    "StepInfo",
    "BatchTrajectory",
    "Trajectory",
    "TuneResult",
    "Unicycle",
    "Union",
    "UnicycleCertificate",
    "available_solvers",
    "batch",
    "check_certificate",
    "default_certificate",
    "make_safe_level",
    "plan_path",
    "read_sdf_world",
    "scenarios",
    "simulate",
    "simulate_batch",
    "sweep",
    "tune",
    "__version__",
]
