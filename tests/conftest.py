"""Shared fixtures (keep small; append yours below)."""

from __future__ import annotations

import pytest

import mininav as mn


@pytest.fixture(scope="session")
def double_integrator():
    return mn.DoubleIntegrator()


@pytest.fixture(scope="session")
def extended_unicycle():
    return mn.ExtendedUnicycle()
