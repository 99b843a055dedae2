"""Static wheel loads of a car standing on uneven ground, against a generator written here.

The generator is a rigid body on four corner springs (suspension and tyre in series) with its
own masses, stiffnesses, unequal half tracks and a lateral CG offset; its equilibrium on a
warped patch of road is solved from the three balances (force, pitch and roll moment) of the
body. Not the pipeline's 7-DOF matrices, not pipeline.synth.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pipeline.identification.model import set_values
from pipeline.identification.static import static_loads, warp_directions, warp_free_loads
from pipeline.vehicle.parameters import VehicleParameters

G = 9.80665


class FourSpringCar:
    """Rigid body of mass ``m_s`` on four corner springs of rate ``k = k_s k_t / (k_s + k_t)``."""

    def __init__(self, rng: np.random.Generator):
        self.m_s = rng.uniform(900.0, 1800.0)
        self.m_u = np.repeat(rng.uniform(25.0, 55.0, 2), 2)  # front, front, rear, rear
        self.a = rng.uniform(0.9, 1.5)
        self.b = rng.uniform(1.2, 1.8)
        self.tf, self.tr = rng.uniform(0.70, 0.82, 2)  # unequal half tracks
        self.y_cg = rng.uniform(-0.04, 0.04)  # CG left of the centre line, m
        self.k_s = np.repeat(rng.uniform(15e3, 45e3, 2), 2)
        self.k_t = np.repeat(rng.uniform(180e3, 320e3, 2), 2)
        self.x = np.array([self.a, self.a, -self.b, -self.b])
        self.y = np.array([self.tf, -self.tf, self.tr, -self.tr])

    def loads(self, road_m: np.ndarray) -> np.ndarray:
        """Wheel loads (FL FR RL RR), N, with the road ``road_m`` (4,) under the wheels."""
        k = self.k_s * self.k_t / (self.k_s + self.k_t)
        # spring force k_i (w_i - c_i) with the body corner c_i = z + y_i phi - x_i theta;
        # unknowns (z, phi, theta) from sum F = m g, sum x F = 0 (CG at x = 0), sum y F = m g y_cg
        arms = np.vstack([np.ones(4), self.x, self.y])  # (3, 4)
        corner = np.column_stack([np.ones(4), self.y, -self.x])  # (4, 3)
        lhs = arms @ (k[:, None] * corner)
        rhs = arms @ (k * road_m) - self.m_s * G * np.array([1.0, 0.0, self.y_cg])
        body = np.linalg.solve(lhs, rhs)
        return self.m_u * G + k * (road_m - corner @ body)

    def vehicle(self, base: VehicleParameters, stiffness_error: float = 0.0) -> VehicleParameters:
        """The same car as a vehicle file (CG on the centre line: the file has no lateral key),
        its stiffnesses off by ``stiffness_error`` (relative) as an identified car's would be."""
        f = 1.0 + stiffness_error
        car = set_values(
            base,
            {
                "sprung_mass_kg": self.m_s,
                "cg_to_front_axle_m": self.a,
                "cg_to_rear_axle_m": self.b,
                "axles.front.unsprung_mass_kg": self.m_u[0],
                "axles.rear.unsprung_mass_kg": self.m_u[2],
                "axles.front.suspension_stiffness_N_per_m": self.k_s[0] * f,
                "axles.rear.suspension_stiffness_N_per_m": self.k_s[2] / f,
                "axles.front.tyre_stiffness_N_per_m": self.k_t[0] / f,
                "axles.rear.tyre_stiffness_N_per_m": self.k_t[2] * f,
            },
        )
        return replace(
            car,
            front=replace(car.front, half_track_m=self.tf),
            rear=replace(car.rear, half_track_m=self.tr),
        )


def _base() -> VehicleParameters:
    from pathlib import Path

    from pipeline.io.vehicle import read_vehicle_file

    return read_vehicle_file(Path(__file__).resolve().parents[1] / "raw/vehicles/sample-sedan.yaml")


def _drive(car: FourSpringCar, roads: list[np.ndarray], rng, noise_N: float = 3.0):
    """Standstills of 4 s on each of ``roads`` with 6 s of driving between them (100 Hz)."""
    parts_t, parts_v, parts_f = [], [], []
    t0 = 0.0
    for j, road in enumerate(roads):
        n_rest, n_move = 400, 600 if j < len(roads) - 1 else 0
        t = t0 + np.arange(n_rest + n_move) * 0.01
        v = np.concatenate([np.zeros(n_rest), np.full(n_move, 8.0)])
        f = np.tile(car.loads(road), (n_rest + n_move, 1))
        parts_t.append(t)
        parts_v.append(v)
        parts_f.append(f + rng.normal(0.0, noise_N, f.shape))
        t0 = t[-1] + 0.01
    return np.concatenate(parts_t), np.concatenate(parts_v), np.vstack(parts_f)


def _warped_patch(car: FourSpringCar, rng) -> np.ndarray:
    """Heights under the four wheels: a road plane (heave, roll, pitch), a diagonal warp of
    4-10 mm and 2 mm of random unevenness per wheel."""
    plane = rng.normal(0, 0.02) + rng.normal(0, 0.01) * car.y + rng.normal(0, 0.01) * car.x
    warp = rng.choice([-1.0, 1.0]) * rng.uniform(0.004, 0.010) * np.array([1.0, -1.0, -1.0, 1.0])
    return plane + warp + rng.normal(0.0, 0.002, 4)


@pytest.mark.parametrize("seed", range(12))
def test_warp_free_loads_recover_the_flat_road_loads_of_an_independent_car(seed):
    rng = np.random.default_rng(500 + seed)
    car = FourSpringCar(rng)
    flat = car.loads(np.zeros(4))
    roads = [_warped_patch(car, rng) for _ in range(3)]
    time, speed, load = _drive(car, roads, rng)
    static = static_loads(time, speed, load, np.full(load.shape, 2.0))
    warped_error = np.abs(static.wheel_load_N / flat - 1).max()
    # the identified car's stiffness split is itself a few per cent off
    result = warp_free_loads(static, car.vehicle(_base(), stiffness_error=0.05 * (-1) ** seed))
    error = np.abs(result.wheel_load_N / flat - 1)
    assert warped_error > 0.01  # the warp alone puts a wheel more than 1 % off ...
    assert error.max() < 3e-3, (warped_error, error)  # ... and its removal within 0.3 %
    # the warp-free balances are untouched
    assert result.wheel_load_N.sum() == pytest.approx(static.wheel_load_N.sum(), rel=1e-12)
    assert result.front_axle_N == pytest.approx(static.front_axle_N, rel=1e-12)
    # (the roll moment about the centre line, not the left wheels' sum: the half tracks differ)
    assert car.y @ result.wheel_load_N == pytest.approx(car.y @ static.wheel_load_N, abs=1e-6)
    # the later standstills are projected too (their spread no longer holds the warp)
    assert np.abs(result.run_load_N / flat - 1).max() < 3e-3
    # the intervals hold the truth (noise 3 N per sample, calibration 2 N per wheel)
    assert np.all(np.abs(result.wheel_load_N - flat) <= 1.96 * result.wheel_load_sd_N + 0.5)


def test_the_warp_pattern_moves_no_balance_and_the_roll_pattern_only_the_lateral_one():
    car = FourSpringCar(np.random.default_rng(3))
    warp, roll = warp_directions(car.vehicle(_base()))
    x, y = car.x, car.y
    assert abs(warp.sum()) < 1e-6 * np.abs(warp).max()
    assert abs(x @ warp) < 1e-6 * np.abs(warp).max()
    assert abs(y @ warp) < 1e-6 * np.abs(warp).max()
    assert abs(roll.sum()) < 1e-9 and abs(x @ roll) < 1e-9
    # the lateral balance: wheel loads' moment about the centre line equals the applied one
    assert y @ roll == pytest.approx(-1.0, rel=1e-9)
    # and the generator's lateral CG offset moves the loads by its moment along that pattern
    shifted = car.loads(np.zeros(4)) - replace_cg(car, 0.0).loads(np.zeros(4))
    np.testing.assert_allclose(shifted, -car.m_s * G * car.y_cg * roll, rtol=1e-9)


def replace_cg(car: FourSpringCar, y_cg: float) -> FourSpringCar:
    other = object.__new__(FourSpringCar)
    other.__dict__.update(car.__dict__, y_cg=y_cg)
    return other
