"""Gymnasium integration (``pip install 'mininav[gym]'``): see :mod:`mininav.integrations.gym`.

Importing it registers ``"mininav/PathFollowing-v0"``.
"""

from .integrations.gym import PathFollowingEnv, SafetyFilterWrapper, VectorSafetyFilterWrapper

__all__ = ["PathFollowingEnv", "SafetyFilterWrapper", "VectorSafetyFilterWrapper"]
