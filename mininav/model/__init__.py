"""The model: control-affine systems (``xdot = f(x) + g(x) u``, ``z = h(x)``) and their certificates."""

from __future__ import annotations

from .certificates import (
    Certificate,
    ExtendedUnicycleCertificate,
    QuadraticCertificate,
    UnicycleCertificate,
    default_certificate,
)
from .systems import ControlAffineSystem, DoubleIntegrator, ExtendedUnicycle, LinearSystem, Unicycle

__all__ = [
    "Certificate",
    "ControlAffineSystem",
    "DoubleIntegrator",
    "ExtendedUnicycle",
    "ExtendedUnicycleCertificate",
    "LinearSystem",
    "QuadraticCertificate",
    "Unicycle",
    "UnicycleCertificate",
    "default_certificate",
]
