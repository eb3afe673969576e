"""ZMP from foot wrenches against point loads on the sole (a physical law: the centre of
pressure of contact forces is their normal-force-weighted mean position)."""

from __future__ import annotations

import numpy as np
import pytest

from zmp_balance.control.wrench import FootWrench, NoContactError, combined_zmp, zmp_from_wrench


def wrench_at(sensor: np.ndarray, points: np.ndarray, forces: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Force and moment about ``sensor`` of contact forces ``forces`` applied at ``points``."""
    return forces.sum(axis=0), np.cross(points - sensor, forces).sum(axis=0)


@pytest.mark.parametrize("seed", range(5))
def test_one_foot_cop_of_point_loads_with_friction(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 6
    points = np.column_stack([rng.uniform(-0.05, 0.2, n), rng.uniform(-0.04, 0.04, n),
                              np.zeros(n)])
    normal = rng.uniform(10.0, 200.0, n)
    # Tangential (friction) forces act in the sole plane: they move no centre of pressure.
    forces = np.column_stack([rng.uniform(-30, 30, n), rng.uniform(-30, 30, n), normal])
    d = 0.037
    sensor = np.array([0.01, -0.005, d])
    f, tau = wrench_at(sensor, points, forces)
    expected = (points[:, :2] * normal[:, None]).sum(axis=0) / normal.sum() - sensor[:2]
    assert zmp_from_wrench(f, tau, d) == pytest.approx(tuple(expected), abs=1e-12)


def test_sensor_height_matters_only_with_a_tangential_force() -> None:
    # One 100 N load at x = 0.1 pushed forward by 20 N; sensor 0.05 m above the sole origin.
    f, tau = wrench_at(np.array([0.0, 0.0, 0.05]), np.array([[0.1, 0.0, 0.0]]),
                       np.array([[20.0, 0.0, 100.0]]))
    assert zmp_from_wrench(f, tau, 0.05)[0] == pytest.approx(0.1, abs=1e-15)
    # Ignoring the height is wrong by d f_x / f_z = 0.05 * 20 / 100 = 0.01 m.
    assert zmp_from_wrench(f, tau, 0.0)[0] == pytest.approx(0.1 + 0.01, abs=1e-15)


def test_two_feet_combine_by_normal_force() -> None:
    left = FootWrench(force=(0.0, 0.0, 300.0), torque=(0.0, -300.0 * 0.02, 0.0),
                      position=(0.0, 0.1))
    right = FootWrench(force=(0.0, 0.0, 100.0), torque=(0.0, 0.0, 0.0), position=(0.0, -0.1))
    # Left CoP (0.02, 0.1) carries 300 N, right (0, -0.1) 100 N.
    assert combined_zmp([left, right]) == pytest.approx((0.015, 0.05), abs=1e-15)


def test_a_foot_in_the_air_is_left_out_and_no_contact_is_an_error() -> None:
    on = FootWrench(force=(0.0, 0.0, 500.0), torque=(0.0, 0.0, 0.0), position=(0.05, 0.1))
    off = FootWrench(force=(0.0, 0.0, 4.0), torque=(1.0, 1.0, 0.0), position=(0.0, -0.1))
    assert combined_zmp([on, off], min_normal_force=10.0) == pytest.approx((0.05, 0.1))
    with pytest.raises(NoContactError):
        combined_zmp([off], min_normal_force=10.0)
    with pytest.raises(NoContactError):
        zmp_from_wrench((0.0, 0.0, -5.0), (0.0, 0.0, 0.0))  # pulled up: no pressure
    with pytest.raises(ValueError, match="non-finite"):
        zmp_from_wrench((0.0, 0.0, float("nan")), (0.0, 0.0, 0.0))
