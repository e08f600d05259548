"""mininav: make a controller safe in a cluttered environment, with Lyapunov guarantees.

Implements the path-following controller with a reference governor and a
safe tube of sublevel sets (eqs. 17-19 of the paper), and the minimally
invasive QP of its Remark 5 that wraps any nominal controller.
"""

from __future__ import annotations

from . import scenarios
from .certificates import (
    Certificate,
    ExtendedUnicycleCertificate,
    QuadraticCertificate,
    UnicycleCertificate,
)
from .controller import PathFollowingController
from .errors import (
    ChatterWarning,
    InfeasibleError,
    InvalidArgumentError,
    MininavError,
    MininavWarning,
    OutsideTubeWarning,
    SolverError,
    SolverNotInstalledError,
)
from .filter import MinimallyInvasiveFilter
from .geometry import Circles, Path
from .governor import Governor
from .info import QuadraticProgram, StepInfo
from .safety import QuadraticLevel, RadialLevel, SafeLevel, SampledLevel, make_safe_level
from .simulate import Trajectory, simulate
from .solvers import available_solvers
from .sweep import sweep  # the function; the module stays importable as mininav.sweep
from .systems import ControlAffineSystem, DoubleIntegrator, ExtendedUnicycle, LinearSystem, Unicycle

__version__ = "0.1.0"

__all__ = [
    "Certificate",
    "ChatterWarning",
    "Circles",
    "ControlAffineSystem",
    "DoubleIntegrator",
    "ExtendedUnicycle",
    "ExtendedUnicycleCertificate",
    "Governor",
    "InfeasibleError",
    "InvalidArgumentError",
    "LinearSystem",
    "MinimallyInvasiveFilter",
    "MininavError",
    "MininavWarning",
    "OutsideTubeWarning",
    "Path",
    "PathFollowingController",
    "QuadraticCertificate",
    "QuadraticLevel",
    "QuadraticProgram",
    "RadialLevel",
    "SafeLevel",
    "SampledLevel",
    "SolverError",
    "SolverNotInstalledError",
    "StepInfo",
    "Trajectory",
    "Unicycle",
    "UnicycleCertificate",
    "available_solvers",
    "make_safe_level",
    "scenarios",
    "simulate",
    "sweep",
    "__version__",
]
