"""Geometry: paths with endpoint (Def. 1) and obstacle sets (the :class:`Obstacles` interface)."""

from __future__ import annotations

from .circles import Circles
from .obstacles import Inflated, Obstacles, PathClearance, Union
from .path import Path

__all__ = ["Circles", "Inflated", "Obstacles", "Path", "PathClearance", "Union"]
