"""The named unit factors against their definitions."""

from __future__ import annotations

import pytest

from pipeline import units


def test_factors_follow_from_their_definitions():
    assert units.KMH_PER_MPS == pytest.approx(3600.0 / 1000.0, rel=0, abs=0)
    assert units.MPS_PER_MPH == pytest.approx(1609.344 / 3600.0, rel=1e-15)
    assert units.M_PER_FT == pytest.approx(12 * units.M_PER_IN, rel=1e-15)
    assert units.M_PER_MM * 1000.0 == 1.0
