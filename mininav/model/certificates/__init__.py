"""Certified Lyapunov pairs (Assumption 2) and their projections ``eta`` (eqs. 25, 29).

Shipped: :class:`QuadraticCertificate` (LQR from CARE, eq. 11),
:class:`UnicycleCertificate` (eqs. 12-14 as corrected in NOTES E4) and
:class:`ExtendedUnicycleCertificate` (Sec. IV-C, NOTES E5).  Importing this
package registers each as the default pair of its system.
"""

from __future__ import annotations

from .base import Certificate
from .check import CertificateReport, check_certificate
from .quadratic import QuadraticCertificate
from .unicycle import ExtendedUnicycleCertificate, UnicycleCertificate, unicycle_radial_level

__all__ = [
    "Certificate",
    "CertificateReport",
    "check_certificate",
    "QuadraticCertificate",
    "UnicycleCertificate",
    "ExtendedUnicycleCertificate",
    "default_certificate",
    "unicycle_radial_level",
]


def default_certificate(system) -> Certificate:
    """The certified pair a shipped system comes with (``system.default_certificate()``)."""
    return system.default_certificate()
