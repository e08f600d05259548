"""python-control interop (``pip install 'mininav[control]'``): see :mod:`mininav.integrations.control`."""

from .integrations.control import create_safety_iosystem

__all__ = ["create_safety_iosystem"]
