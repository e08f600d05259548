"""The model: control-affine systems (``xdot = f(x) + g(x) u``, ``z = h(x)``) and their certificates."""

from __future__ import annotations

from .certificates import (
    Certificate,
    CertificateReport,
    ExtendedUnicycleCertificate,
    QuadraticCertificate,
    UnicycleCertificate,
    check_certificate,
    default_certificate,
)
from .systems import ControlAffineSystem, DoubleIntegrator, ExtendedUnicycle, LinearSystem, Unicycle

__all__ = [
    "Certificate",
    "CertificateReport",
    "ControlAffineSystem",
    "DoubleIntegrator",
    "ExtendedUnicycle",
    "ExtendedUnicycleCertificate",
    "LinearSystem",
    "QuadraticCertificate",
    "Unicycle",
    "UnicycleCertificate",
    "check_certificate",
    "default_certificate",
]
