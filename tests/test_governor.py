"""The reference governor, eq. (19) with the sign of NOTES E1."""

import pytest

import mininav as mn


def test_tau_advances_only_inside_the_tube():
    gov = mn.Governor(c=10.0, length=5.0)
    assert gov.rate(V=0.1, d=0.3, tau=1.0) == pytest.approx(2.0)  # c (d - V), not c (V - d)
    assert gov.rate(V=0.3, d=0.1, tau=1.0) == 0.0
    assert gov.rate(V=0.2, d=0.2, tau=1.0) == 0.0


def test_tau_is_capped_at_2T():
    gov = mn.Governor(c=10.0, length=5.0)
    assert gov.rate(V=0.0, d=1.0, tau=9.5) == pytest.approx(0.5)
    assert gov.rate(V=0.0, d=1.0, tau=10.0) == 0.0
    assert gov.rate(V=0.0, d=1.0, tau=10.5) == 0.0


def test_gain_must_be_positive():
    with pytest.raises(mn.MininavError, match="c must be a finite number > 0"):
        mn.Governor(c=0.0, length=1.0)
