"""Gymnasium integration (``pip install 'mininav[gym]'``): see :mod:`mininav.integrations.gym`.

Importing it registers ``"mininav/PathFollowing-v0"``.
"""

from .integrations.gym import (
    MAP_SCENES,
    PathFollowingEnv,
    SafetyFilterWrapper,
    VectorSafetyFilterWrapper,
    map_scenario,
)

__all__ = [
    "MAP_SCENES",
    "PathFollowingEnv",
    "SafetyFilterWrapper",
    "VectorSafetyFilterWrapper",
    "map_scenario",
]
