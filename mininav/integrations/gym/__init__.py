"""Gymnasium integration: a safety shield around any environment (``pip install 'mininav[gym]'``).

Laid out as Gymnasium lays out its own wrappers:

* :mod:`.wrappers`: :class:`SafetyFilterWrapper`, the shield around one environment;
* :mod:`.vector`: :class:`VectorSafetyFilterWrapper`, its twin around a vector environment;
* :mod:`.env`: :class:`PathFollowingEnv` (with :func:`map_scenario` and :data:`MAP_SCENES`);
* :mod:`.shield`: what the two shields share (the controller they run, the cost rule
  :func:`~.shield.outside_tube`, the episode counts).

Importing this package (or :mod:`mininav.gym`) registers :class:`PathFollowingEnv` as
``"mininav/PathFollowing-v0"``.
"""

from .env import MAP_SCENES, PathFollowingEnv, map_scenario
from .shield import outside_tube as outside_tube
from .vector import VectorSafetyFilterWrapper
from .wrappers import SafetyFilterWrapper

__all__ = [
    "MAP_SCENES",
    "PathFollowingEnv",
    "SafetyFilterWrapper",
    "VectorSafetyFilterWrapper",
    "map_scenario",
]
