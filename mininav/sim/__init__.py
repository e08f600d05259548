"""Closed-loop simulation: continuous time (:func:`simulate`) and sampled data (``dt=``)."""

from __future__ import annotations

from .batch import BatchTrajectory, simulate_batch
from .continuous import simulate
from .sampled import simulate_sampled
from .trajectory import Trajectory

__all__ = ["BatchTrajectory", "Trajectory", "simulate", "simulate_batch", "simulate_sampled"]
