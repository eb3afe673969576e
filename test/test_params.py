"""Parameter validation: every bad value is a one-line ParameterError naming the field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.config import controller_config, plant_config
from zmp_balance.config.files import load_parameter_file
from zmp_balance.config.schema import SCHEMA
from zmp_balance.control.design import LqWeights, parse_weight_matrix
from zmp_balance.control.model import RobotParameters
from zmp_balance.errors import ParameterError


def _error(call, *args, **kwargs) -> ParameterError:
    with pytest.raises(ParameterError) as info:
        call(*args, **kwargs)
    assert "\n" not in str(info.value)
    return info.value


def test_defaults_are_the_papers():
    robot = RobotParameters()
    assert (robot.m1, robot.m2, robot.l1, robot.l2, robot.g) == (30.0, 40.0, 1.0, 0.5, 9.81)
    w = LqWeights()
    assert w.W == 1000.0
    assert np.diag(w.Q_tilde).tolist() == [1.0, 1.0, 0.01, 0.01, 5000.0, 1.0]
    assert np.diag(w.R_tilde).tolist() == [1.0, 0.01]
    config = controller_config({})
    assert config.sagittal.robot == robot and config.sagittal.weights == w


@pytest.mark.parametrize(("field", "value"), [
    ("m1", 0.0), ("m1", -1.0), ("m2", math.nan), ("m2", -5.0), ("l1", 0.0), ("l1", math.inf),
    ("l2", -0.1), ("g", 0.0), ("m1", "heavy"), ("g", True),
])
def test_robot_parameters_reject_bad_values(field, value):
    error = _error(RobotParameters, **{field: value})
    assert error.name == f"robot.{field}"
    assert f"'robot.{field}'" in str(error)


@pytest.mark.parametrize(("key", "value"), [
    ("robot.m1", 0.0), ("robot.m2", -3.0), ("robot.l1", -1.0), ("robot.g", math.nan),
    ("control_rate_hz", 0.0), ("design", "optimal"), ("acceleration_limits", [10.0, -1.0]),
    ("acceleration_limits", [10.0]), ("support_interval", [0.2, -0.05]),
    ("allow_l2_zero", "yes"), ("state_timeout", 0.0), ("joint_names", ["a", "a"]),
])
def test_controller_config_rejects_bad_values(key, value):
    assert _error(controller_config, {key: value}).name == key


def test_l2_zero_needs_the_override():
    error = _error(controller_config, {"robot.l2": 0.0})
    assert error.name == "robot.l2" and "allow_l2_zero" in str(error)
    config = controller_config({"robot.l2": 0.0, "allow_l2_zero": True})
    assert config.sagittal.robot.l2 == 0.0


@pytest.mark.parametrize(("value", "rule"), [
    ([1.0] * 5, "must have 6"),
    ([1.0] * 35, "must have 6"),
    ([1, 0, 0, 0, 0, 0, 0.5] + [0] * 29, "symmetric"),
    ([1.0, -1.0, 1.0, 1.0, 1.0, 1.0], "positive semidefinite"),
    ([1.0, math.nan, 1.0, 1.0, 1.0, 1.0], "finite"),
])
def test_q_tilde_rules(value, rule):
    error = _error(controller_config, {"weights.Q_tilde": value})
    assert error.name == "weights.Q_tilde" and rule in str(error)


def test_weight_matrix_layouts():
    full = np.arange(36, dtype=float).reshape(6, 6)
    full = full + full.T + 100 * np.eye(6)
    assert parse_weight_matrix("w", full.ravel().tolist(), 6) == pytest.approx(full)
    assert parse_weight_matrix("w", [1, 2], 2) == pytest.approx(np.diag([1.0, 2.0]))
    assert _error(parse_weight_matrix, "weights.R_tilde", [1.0, math.inf], 2).name \
        == "weights.R_tilde"
    assert "positive definite" in str(_error(parse_weight_matrix, "r", [1.0, 0.0], 2,
                                             positive_definite=True))
    assert _error(controller_config, {"weights.W": -1.0}).name == "weights.W"


def test_unknown_key_is_named_with_a_hint():
    error = _error(controller_config, {"robot.mass1": 3.0})
    assert error.name == "robot.mass1" and "unknown parameter" in str(error)
    hint = _error(controller_config, {"m1": 3.0})
    assert "robot.m1" in str(hint)


def _write(tmp_path, text: str):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return path


def test_load_parameter_file_merges_general_and_node_sections(tmp_path):
    path = _write(tmp_path, """
/**:
  ros__parameters:
    robot:
      m1: 25.0
      m2: 45.0
/**/controller:
  ros__parameters:
    robot:
      m1: 20.0
    weights:
      W: 500.0
plant_simulator:
  ros__parameters:
    physics_rate_hz: 2000.0
""")
    values = load_parameter_file(path, "controller")
    assert values == {"robot.m1": 20.0, "robot.m2": 45.0, "weights.W": 500.0}
    config = controller_config(values)
    plane = config.sagittal
    assert (plane.robot.m1, plane.robot.m2, plane.weights.W) == (20.0, 45.0, 500.0)


@pytest.mark.parametrize(("text", "name", "rule"), [
    ("controller:\n  ros__parameters:\n    robot:\n      mass1: 3.0\n", "robot.mass1",
     "unknown parameter"),
    ("controller:\n  robot:\n    m1: 3.0\n", "controller", "ros__parameters"),
    ("- 1\n- 2\n", None, "must map node names"),
    ("controller: [1, 2\n", None, "not valid YAML"),
    ("controller:\n  ros__parameters: [1, 2]\n", "controller.ros__parameters", "mapping"),
])
def test_bad_files(tmp_path, text, name, rule):
    error = _error(load_parameter_file, _write(tmp_path, text), "controller")
    assert rule in str(error)
    if name is not None:
        assert error.name == name


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_parameter_file(tmp_path / "absent.yaml")


def test_schema_is_consistent():
    names = [spec.name for spec in SCHEMA]
    assert len(names) == len(set(names))
    for spec in SCHEMA:
        assert spec.description and spec.nodes
        if spec.choices:
            assert spec.default in spec.choices
        if spec.min_value is not None and spec.kind == "double":
            assert spec.default >= spec.min_value


# -- balance_mode and mpc.* (support-aware balance) -------------------------------------------


def test_balance_mode_defaults_to_the_lq_servo_and_mpc_needs_the_discrete_design():
    config = controller_config({})
    assert config.balance_mode == "lq"
    assert controller_config({"balance_mode": "mpc"}).balance_mode == "mpc"
    error = _error(controller_config,
                   {"balance_mode": "mpc", "design": "continuous"})
    assert error.name == "balance_mode" and "design: discrete" in str(error)
    assert _error(controller_config, {"balance_mode": "qp"}).name == "balance_mode"


def test_mpc_defaults():
    config = controller_config({"balance_mode": "mpc"})
    options = config.mpc
    assert options.blocks == (0.002, 0.004, 0.008, 0.016, 0.03, 0.05, 0.08, 0.12, 0.2, 0.3)
    assert options.horizon == 1.2
    assert config.sagittal.mpc_joint_bounds == (-0.3, 0.3, -0.7, 0.5)
    assert (options.zmp_margin, options.time_budget, options.slack_weight) == (0.005, 0.25, 1e4)
    assert options.inject_failure_every == 0


@pytest.mark.parametrize(("key", "value", "rule"), [
    ("mpc.zmp_margin", -0.001, ">= 0"),
    ("mpc.zmp_margin", 0.009, "reference_margin - 0.002"),  # 0.01 - 0.002 = 0.008 at most
    ("mpc.horizon", 0.0, "> 0"),
    ("mpc.horizon", 6.0, "<= 5"),
    ("mpc.blocks", [], "1 to 40"),
    ("mpc.blocks", [0.1, -0.1], "> 0 s"),
    ("mpc.blocks", [1.0, 0.5], "at most mpc.horizon"),  # 1.5 s > 1.2 s
    ("mpc.joint_bounds", [0.1, 0.3, -0.7, 0.7], "min < 0 < max"),
    ("mpc.joint_bounds", [-0.3, 0.3, -0.7], "4 elements"),
    ("mpc.time_budget", 0.0, "> 0"),
    ("mpc.time_budget", 1.5, "<= 1"),
    ("mpc.slack_weight", 0.0, "> 0"),
    ("mpc.inject_failure_every", -1, "integer >= 0"),
    ("mpc.inject_failure_every", 1.5, "integer >= 0"),
])
def test_mpc_options_reject_bad_values_in_one_line(key, value, rule):
    error = _error(controller_config, {"balance_mode": "mpc", key: value})
    assert error.name == key and rule in str(error), str(error)


def test_the_margin_rule_binds_only_in_mpc_mode_and_follows_reference_margin():
    # lq: mpc.* is not used, only checked on its own.
    assert controller_config({"mpc.zmp_margin": 0.01}).mpc.zmp_margin == 0.01
    # mpc: reference_margin 0.02 allows up to 0.018.
    config = controller_config({"balance_mode": "mpc", "reference_margin": 0.02,
                                               "mpc.zmp_margin": 0.018})
    assert config.mpc.zmp_margin == 0.018
    error = _error(controller_config, {"balance_mode": "mpc",
                                                      "reference_margin": 0.005})
    assert "0.003 m" in str(error)


def test_point_mass_tipping_is_a_point_mass_option():

    assert plant_config({}).tipping is False
    assert plant_config({"point_mass.tipping": True}).tipping is True
    for overrides in ({"point_mass.tipping": "yes"},
                      {"point_mass.tipping": True, "engine": "mujoco"},
                      {"point_mass.tipping": True, "zmp_model": "linear"}):
        assert _error(plant_config, overrides).name == "point_mass.tipping"
