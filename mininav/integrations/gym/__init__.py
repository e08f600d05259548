"""Gymnasium integration (``pip install 'mininav[gym]'``), as a package: see :mod:`.vector` for now."""

from .vector import (
    MAP_SCENES,
    PathFollowingEnv,
    SafetyFilterWrapper,
    VectorSafetyFilterWrapper,
    map_scenario,
)
from .vector import outside_tube as outside_tube

__all__ = [
    "MAP_SCENES",
    "PathFollowingEnv",
    "SafetyFilterWrapper",
    "VectorSafetyFilterWrapper",
    "map_scenario",
]
