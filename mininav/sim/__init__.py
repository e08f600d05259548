"""Closed-loop simulation: continuous time (:func:`simulate`) and sampled data (``dt=``)."""

from __future__ import annotations

from .continuous import simulate
from .sampled import simulate_sampled
from .trajectory import Trajectory

__all__ = ["Trajectory", "simulate", "simulate_sampled"]
