"""The scenarios of the golden traces (record_golden.py wrote them, test_golden.py checks them).

Each case is a parameter set (one flat dict for both nodes, as a shared YAML gives them) and
one scenario: the loop starts at rest, the ZMP reference steps to ``step`` (x, y) [m] at
:data:`STEP_TIME`, and at ``push_time`` the robot is pushed: a hip impulse ``hip_push``
[N·s] where the engine has a hip to push, else the joint-velocity impulse ``joint_push``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

STEP_TIME = 0.5
"""When the reference steps [s]."""


@dataclass(frozen=True)
class Case:
    params: dict[str, Any] = field(default_factory=dict)
    step: tuple[float, float] = (0.1, 0.0)
    push_time: float = 4.0
    hip_push: float = 0.0
    joint_push: tuple[float, float] = (0.05, 0.0)
    duration: float = 5.0
    model_file: bool = False
    """Engine mujoco reading the generated model from a file (mujoco.model_file)."""


TWO = {"planes": ["sagittal", "lateral"]}
MJ = {"engine": "mujoco"}

CASES: dict[str, Case] = {
    "pm_accel_lq": Case(),
    "pm_accel_lq_continuous": Case({"design": "continuous"}),
    "pm_accel_lq_noise": Case({"noise.seed": 3, "noise.joint_position_std": 1e-4,
                               "noise.joint_velocity_std": 1e-3, "noise.zmp_std": 1e-3}),
    "pm_accel_lq_linear_zmp": Case({"zmp_model": "linear"}),
    "pm_velocity_lq": Case({"command_interface": "velocity"}),
    "pm_position_lq": Case({"command_interface": "position"}),
    "pm_position_nolead": Case({"command_interface": "position", "servo.lead": False,
                                "servo.bandwidth_hz": [5.0, 8.0]}),
    "pm_accel_lq_wrench": Case({"zmp_source": "wrench"}),
    "pm_tipping_lq": Case({"point_mass.tipping": True}, hip_push=10.0),
    "pm_tipping_mpc": Case({"point_mass.tipping": True, "balance_mode": "mpc"}, hip_push=20.0),
    "pm_accel_mpc": Case({"balance_mode": "mpc"}, step=(0.3, 0.0), joint_push=(0.0, 0.0)),
    "pm2_accel_lq": Case(TWO, step=(0.1, 0.03)),
    "pm2_accel_lq_wrench": Case({**TWO, "zmp_source": "wrench"}, step=(0.1, 0.03)),
    "mj_accel_lq": Case(MJ, hip_push=10.0),
    "mj_accel_lq_wrench": Case({**MJ, "zmp_source": "wrench"}, hip_push=5.0),
    "mj_accel_mpc": Case({**MJ, "balance_mode": "mpc"}, hip_push=20.0),
    "mj_velocity_lq": Case({**MJ, "command_interface": "velocity"}, hip_push=5.0),
    "mj_position_lq": Case({**MJ, "command_interface": "position"}, hip_push=5.0),
    "mj_file_accel_lq": Case(MJ, hip_push=10.0, model_file=True),
    "mj2_accel_lq": Case({**MJ, **TWO}, step=(0.1, 0.03), joint_push=(0.0, 0.0)),
}
