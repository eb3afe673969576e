"""The offline closed loop against plant engines: the point-mass engine reproduces the
independent loop of analysis.simulation; the default MuJoCo robot tracks the paper's step
with its foot flat and in place; pushes; the bisection of the largest push."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from zmp_balance.analysis.rigid_body import (
    Push,
    closed_loop,
    controller_design,
    largest_push,
    mujoco_factory,
    recovered,
)
from zmp_balance.analysis.simulation import DEFAULT_STEP, simulate_sampled
from zmp_balance.config import controller_config, plant_config
from zmp_balance.control.reference import ReferenceProfile
from zmp_balance.plants.base import (
    HIP_PUSH,
    FootState,
    Measurement,
    Physics,
    PlantDivergedError,
    PlantSample,
)
from zmp_balance.plants.drives import AccelerationDrive
from zmp_balance.plants.plant import Plant, make_plant

DESIGN = controller_design()
STAND = ReferenceProfile("constant", value=0.0)


def mujoco_plant():
    return mujoco_factory(plant_config({"engine": "mujoco"}))()


def test_the_design_is_the_controller_nodes():
    config = controller_config({})
    from zmp_balance.control.controller import design_for

    assert np.array_equal(controller_design(config).K, design_for(config).K)


def test_the_point_mass_engine_in_the_loop_reproduces_simulate_sampled():
    plant = make_plant(plant_config({}))
    run = closed_loop(plant, DESIGN, DEFAULT_STEP, 4.0)
    reference = simulate_sampled(DESIGN, controller_config({}).sagittal.robot,
                                 DEFAULT_STEP, duration=4.0, rate_hz=500.0,
                                 limits=(10.0, 30.0))
    # simulate_sampled logs every physics step (1 kHz), closed_loop every control step.
    assert run.theta == pytest.approx(reference.theta[::2], abs=1e-12)
    assert run.dtheta == pytest.approx(reference.dtheta[::2], abs=1e-12)
    assert run.u == pytest.approx(reference.u[::2], abs=1e-12)
    assert run.metrics.rise_time == pytest.approx(reference.metrics.rise_time, abs=2e-3)


def test_the_default_mujoco_robot_tracks_the_step_with_the_foot_flat_and_in_place():
    run = closed_loop(mujoco_plant(), DESIGN, DEFAULT_STEP, 6.0)
    assert not run.fell and run.in_contact.all()
    m = run.metrics
    assert m.settling_time < 4.0  # then within 2 % of the step for good (StepMetrics)
    settled = run.t >= m.settling_time + 0.01
    assert np.all(np.abs(run.p[settled] - 0.1) <= 0.02 * 0.1)
    assert run.tilt.max() < math.radians(0.5)
    assert run.slip.max() < 5e-3
    # The point masses' loop and the rigid bodies' agree to what the spheres' inertia and
    # the light foot shift (docs/mujoco.md): rise within 2 %, undershoot within 1 mm.
    point_mass = closed_loop(make_plant(plant_config({})), DESIGN,
                             DEFAULT_STEP, 6.0).metrics
    assert m.rise_time == pytest.approx(point_mass.rise_time, rel=0.02)
    assert m.undershoot == pytest.approx(point_mass.undershoot, abs=1e-3)


def test_a_moderate_hip_push_is_recovered_and_a_large_one_falls():
    gentle = closed_loop(mujoco_plant(), DESIGN, STAND, 4.0, pushes=[Push(0.5, hip=10.0)])
    assert recovered(gentle)
    assert gentle.theta[:, 0].max() > 0.02  # it did lean forward, and came back
    hard = closed_loop(mujoco_plant(), DESIGN, STAND, 4.0, pushes=[Push(0.5, hip=80.0)])
    assert hard.fell and not recovered(hard)
    assert hard.fallen.sum() == 1 and hard.fallen[-1]  # the run stops at the fall
    assert hard.t[-1] < 2.0


class _Threshold(Physics):
    """A fake physics that falls when pushed harder than ``limit`` N·s (bisection check)."""

    capabilities = frozenset({HIP_PUSH})

    def __init__(self, limit: float) -> None:
        self.limit = limit
        self.down = False

    def push_hip(self, axis: int, impulse: float) -> bool:
        self.down = abs(impulse) > self.limit
        return True

    def push_joints(self, plane: int, deltas: tuple[float, float]) -> bool:
        return True

    def step(self, t: float, h: float, drive) -> None:
        if self.limit < 0:
            raise PlantDivergedError("fake blow-up")

    def measure(self) -> Measurement:
        return Measurement((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), False, (0.0, 0.0, 0.0),
                           (0.0, 0.0, 0.0), FootState(fallen=self.down))


class _SensorOffset(Plant):
    """The sensor's ZMP (0.01) differs from the true one (0.0)."""

    def sample(self) -> PlantSample:
        return dataclasses.replace(super().sample(), zmp=(0.01, 0.0))


def _threshold(limit: float) -> Plant:
    config = plant_config({})
    return _SensorOffset(config, _Threshold(limit), AccelerationDrive(config))


def test_the_bisection_finds_the_largest_recovered_push_to_the_tolerance():
    found = largest_push(lambda: _threshold(7.3), DESIGN, settle=0.6, high=50.0,
                             tolerance=0.1)
    assert 7.2 <= found <= 7.3
    assert largest_push(lambda: _threshold(99.0), DESIGN, settle=0.6, high=50.0) == 50.0


def test_a_blow_up_ends_the_run_with_its_message():
    run = closed_loop(_threshold(-1.0), DESIGN, STAND, 1.0)
    assert run.diverged == "fake blow-up" and run.fell and len(run.t) == 1


def test_the_run_logs_the_true_zmp_and_the_controller_acts_on_the_measured_one():
    run = closed_loop(_threshold(99.0), DESIGN, STAND, 0.1)
    assert np.all(run.p == 0.0)
    # z = ∫(p_ref − p_measured) dt = −0.01 t drives u through K's z column.
    controller_z = -0.01 * run.t
    k = DESIGN.K
    assert run.u[:, 0] == pytest.approx(-k[0, 4] * controller_z, rel=1e-9, abs=1e-12)


def test_the_largest_mujoco_push_is_recovered_and_a_little_more_is_not():
    tolerance = 4.0
    found = largest_push(mujoco_plant, DESIGN, -1.0, settle=3.0, high=40.0,
                             tolerance=tolerance)
    assert found > 0.0
    for impulse, expected in ((found, True), (found + tolerance, False)):
        run = closed_loop(mujoco_plant(), DESIGN, STAND, 3.5,
                          pushes=[Push(0.5, hip=-impulse)])
        assert recovered(run) is expected


def test_an_ankle_push_past_the_toe_tips_the_free_foot_but_not_the_bolted_one():
    # 0.3 rad/s on θ̇1: the point masses' ZMP swings to ~0.47 m, past the toe (0.2 m); the
    # bolted-down point-mass foot does not care, the free MuJoCo foot tips. (0.2 rad/s is right
    # at the free foot's limit, docs/mujoco.md; the default push.impulse, 0.1, is recovered.)
    impulse = (0.3, 0.0)
    bolted = closed_loop(make_plant(plant_config({})), DESIGN, STAND, 4.5,
                         pushes=[Push(0.5, joints=impulse)])
    assert recovered(bolted) and bolted.p.max() > 0.4
    free = closed_loop(mujoco_plant(), DESIGN, STAND, 4.5, pushes=[Push(0.5, joints=impulse)])
    assert free.fell and free.p.max() == pytest.approx(0.2, abs=2e-3)  # the CoP at the toe
    half = closed_loop(mujoco_plant(), DESIGN, STAND, 4.5, pushes=[Push(0.5, joints=(0.1, 0.0))])
    assert recovered(half) and half.p.max() < 0.2
