"""Configuration at the edge: the parameter schema, the parsers that turn parameters into the
core's typed options, and ROS 2 parameter files read without ROS.

It imports the core (``zmp_balance.control``, ``zmp_balance.plants``); the core never
imports it (test/test_architecture.py checks the rule).
"""

from zmp_balance.config.files import load_parameter_file
from zmp_balance.config.parse import controller_config, plant_config, setpoint_config
from zmp_balance.config.schema import (
    ANALYSIS,
    CONTROLLER,
    PLANT,
    SCHEMA,
    SCHEMA_BY_NAME,
    SETPOINT,
    ParamSpec,
    check_known,
    defaults,
    specs_for,
)

__all__ = [
    "ANALYSIS",
    "CONTROLLER",
    "PLANT",
    "SCHEMA",
    "SCHEMA_BY_NAME",
    "SETPOINT",
    "ParamSpec",
    "check_known",
    "controller_config",
    "defaults",
    "load_parameter_file",
    "plant_config",
    "setpoint_config",
    "specs_for",
]
