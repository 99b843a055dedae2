"""The named unit factors against their definitions."""

from __future__ import annotations

import pytest

from pipeline import units


def test_factors_follow_from_their_definitions():
    assert units.KMH_PER_MPS == pytest.approx(3600.0 / 1000.0, rel=0, abs=0)
    assert units.MPS_PER_MPH == pytest.approx(1609.344 / 3600.0, rel=1e-15)
    assert units.M_PER_FT == pytest.approx(12 * units.M_PER_IN, rel=1e-15)
    assert units.M_PER_MM * 1000.0 == 1.0


def test_unit_tables_convert_to_si():
    assert units.SPEED_UNITS["km/h"] * units.KMH_PER_MPS == pytest.approx(1.0, rel=1e-15)
    assert units.SPEED_UNITS["mph"] == units.MPS_PER_MPH
    assert units.LENGTH_UNITS == {"m": 1.0, "mm": 1e-3, "ft": 0.3048, "in": 0.0254}
    assert units.TIME_UNITS == {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
    assert units.M_PER_MIL == pytest.approx(units.M_PER_IN / 1000.0, rel=1e-15)
    assert units.M_PER_KM * units.M_PER_MM == 1.0


#: Unit factors (and standard gravity) that only pipeline/units.py (or schema.py, for g) may
#: spell out: anywhere else in the package they must be used by name.
_NAMED = {3.6: "KMH_PER_MPS", 0.44704: "MPS_PER_MPH", 0.3048: "M_PER_FT", 0.0254: "M_PER_IN"}
_NAMED |= {9.80665: "schema.GRAVITY_MPS2", 9.81: "schema.GRAVITY_MPS2"}


def test_no_unit_factor_is_spelled_out_outside_units():
    import ast
    from pathlib import Path

    package = Path(units.__file__).parent
    found = []
    for path in sorted(package.rglob("*.py")):
        if path.name in ("units.py", "schema.py") and path.parent == package:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and type(node.value) is float:
                if node.value in _NAMED:
                    where = f"{path.relative_to(package.parent)}:{node.lineno}"
                    found.append(f"{where}: {node.value} (use {_NAMED[node.value]})")
    assert found == []
