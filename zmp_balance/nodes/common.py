"""Shared rclpy adapter code: parameters from the SCHEMA, QoS profiles, a clean main().

Parameters: :func:`read_parameters` takes the node's overrides (``--params-file``, ``-p``),
rejects names no node of this package knows (a typo in a YAML file is an error, not a silent
default), accepts an integer where a double is declared (``W: 1000`` means 1000.0) and checks
the other types, and merges them over the SCHEMA defaults. The node validates that flat dict
with its parser of :mod:`zmp_balance.config.parse` (``controller_config``, ``plant_config``,
``setpoint_config``) and only then :func:`declare_parameters` declares them with descriptors
(type, description, range, choices, read-only), so a bad value fails with the parser's
one-line message. :func:`run` turns a ParameterError/LqDesignError into one
``[FATAL]`` log line and exit status 2, and Ctrl-C (SIGINT) into a quiet exit 0.
"""

from __future__ import annotations

import array
import math
import os
import signal
import sys
from collections.abc import Callable, Collection, Mapping
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from zmp_balance.config.schema import ROS_BUILTIN_PARAMETERS, ParamSpec, check_known, specs_for
from zmp_balance.control.design import LqDesignError
from zmp_balance.errors import ParameterError

__all__ = [
    "COMMAND_QOS",
    "EVENT_QOS",
    "LATCHED_QOS",
    "RELIABLE_QOS",
    "SENSOR_PUBLISH_QOS",
    "SENSOR_SUBSCRIBE_QOS",
    "declare_parameters",
    "make_executor",
    "plain",
    "read_parameters",
    "run",
    "set_thread_priority",
]

# --------------------------------------------------------------------------------------------
# QoS. Publishers are reliable (they match reliable and best-effort subscribers alike: rviz,
# robot_state_publisher and `ros2 topic echo` all connect); high-rate subscriptions are
# best-effort depth 1 (only the newest sample matters; a retransmitted old one is worse than
# none) and therefore also match any publisher.

SENSOR_PUBLISH_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                history=HistoryPolicy.KEEP_LAST,
                                durability=DurabilityPolicy.VOLATILE)
"""joint_states, zmp/measured, joint_acceleration_command publishers."""

SENSOR_SUBSCRIBE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                                  history=HistoryPolicy.KEEP_LAST,
                                  durability=DurabilityPolicy.VOLATILE)
"""joint_states, zmp/measured, joint_acceleration_command subscriptions."""

COMMAND_QOS = SENSOR_PUBLISH_QOS

RELIABLE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
"""diagnostics, zmp/reference subscription, push: every message counts."""

EVENT_QOS = RELIABLE_QOS

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""zmp/reference and zmp/at_support_edge publishers: a late subscriber gets the current value
(transient-local publishers also match volatile subscribers)."""


# --------------------------------------------------------------------------------------------
# Parameters


def plain(value: Any) -> Any:
    """A parameter value as plain Python (arrays become lists)."""
    if isinstance(value, array.array | tuple | list):
        return list(value)
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


_EXPECTED = {
    "bool": Parameter.Type.BOOL,
    "integer": Parameter.Type.INTEGER,
    "double": Parameter.Type.DOUBLE,
    "string": Parameter.Type.STRING,
    "double_array": Parameter.Type.DOUBLE_ARRAY,
    "integer_array": Parameter.Type.INTEGER_ARRAY,
    "string_array": Parameter.Type.STRING_ARRAY,
}

_TYPE_WORDS = {
    "bool": "true or false",
    "integer": "an integer",
    "double": "a number",
    "string": "a string",
    "double_array": "a list of numbers",
    "integer_array": "a list of integers",
    "string_array": "a list of strings",
}


def _coerce(spec: ParamSpec, parameter: Parameter) -> Parameter:
    """Integers where doubles are declared become doubles; other mismatches are errors."""
    expected = _EXPECTED[spec.kind]
    kind = parameter.type_
    if kind == expected:
        return parameter
    if expected == Parameter.Type.DOUBLE and kind == Parameter.Type.INTEGER:
        return Parameter(spec.name, value=float(parameter.value))
    if expected == Parameter.Type.DOUBLE_ARRAY and kind == Parameter.Type.INTEGER_ARRAY:
        return Parameter(spec.name, value=[float(x) for x in parameter.value])
    raise ParameterError(spec.name, plain(parameter.value), f"must be {_TYPE_WORDS[spec.kind]}")


def read_parameters(node: Node, node_name: str,
                    names: Collection[str] | None = None) -> dict[str, Any]:
    """SCHEMA defaults of ``node_name`` overlaid with the node's overrides, as plain Python.

    Raises ParameterError for an override no node of this package knows or of the wrong type.
    Overrides meant for other nodes of the package (e.g. ``/**`` keys) are left alone.
    ``names``: only these parameters (the unknown names are then not looked for).
    """
    overrides: dict[str, Parameter] = node._parameter_overrides
    if names is None:
        check_known({name: plain(p.value) for name, p in overrides.items()
                     if name not in ROS_BUILTIN_PARAMETERS})
    values: dict[str, Any] = {}
    for spec in specs_for(node_name):
        if names is not None and spec.name not in names:
            continue
        if spec.name in overrides:
            coerced = _coerce(spec, overrides[spec.name])
            overrides[spec.name] = coerced  # so the declared value has the declared type
            values[spec.name] = plain(coerced.value)
        else:
            values[spec.name] = plain(spec.default)
    return values


def _descriptor(spec: ParamSpec, read_only: bool) -> ParameterDescriptor:
    description = spec.description
    constraints = ""
    if spec.choices:
        constraints = f"one of: {', '.join(spec.choices)}"
    descriptor = ParameterDescriptor(description=description, additional_constraints=constraints,
                                     read_only=read_only)
    if spec.array_kind:
        # rclpy declares [] as a byte array; a list of the real kind must still be accepted.
        descriptor.dynamic_typing = True
    if spec.kind == "double" and (spec.min_value is not None or spec.max_value is not None):
        low = -math.inf if spec.min_value is None else float(spec.min_value)
        high = math.inf if spec.max_value is None else float(spec.max_value)
        descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high,
                                                              step=0.0)]
    elif spec.kind == "integer" and (spec.min_value is not None or spec.max_value is not None):
        low = -(2**63) if spec.min_value is None else int(spec.min_value)
        high = 2**63 - 1 if spec.max_value is None else int(spec.max_value)
        descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=0)]
    return descriptor


def declare_parameters(node: Node, node_name: str, values: Mapping[str, Any]) -> None:
    """Declare ``node_name``'s SCHEMA parameters with descriptors and the (validated) values;
    read-only unless the spec says the node takes a change while running (``live``). Only
    those in ``values`` that the node has not declared yet (a lifecycle node declares its
    process options at start, the rest at its first configure)."""
    for spec in specs_for(node_name):
        if spec.name not in values or node.has_parameter(spec.name):
            continue
        value = values[spec.name]
        if spec.kind == "double":
            value = float(value)
        elif spec.kind == "double_array":
            value = [float(x) for x in value]
        if spec.choices and value not in spec.choices:  # e.g. executor, which no config reads
            raise ParameterError(spec.name, value, f"must be one of {', '.join(spec.choices)}")
        try:
            node.declare_parameter(spec.name, value, _descriptor(spec, spec.read_only(node_name)),
                                   ignore_override=True)
        except ParameterException as error:
            raise ParameterError(spec.name, value, str(error)) from None


# --------------------------------------------------------------------------------------------
# Executors and main()

EVENTS_STOP_POLL = 0.1
"""Seconds: the EventsExecutor loop of :func:`run` returns to Python this often, so the
SIGINT/SIGTERM handler (which runs only between Python bytecodes) sees its turn."""


def make_executor(kind: str = "events"):
    """The ``executor`` parameter: ``events``, rclpy.experimental.EventsExecutor (wait and
    dispatch in C++; the default), or ``single``, rclpy's SingleThreadedExecutor.

    Measured by ``python -m benchmarks`` (docs/performance.md): the controller at 1 kHz takes
    about half the CPU with ``events``. Its ``spin()`` is not usable here: it never returns to
    Python for a signal handler and, spun from a thread, busy-waits at 100 % of a core without
    running callbacks; it has no guard conditions either. :func:`run` therefore spins it with
    ``spin_once(EVENTS_STOP_POLL)``, which idles at ~0 % CPU and stops within 0.1 s.
    """
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind != "single":
        raise ParameterError("executor", kind, "must be one of single, events")
    return SingleThreadedExecutor()


def set_thread_priority(priority: int, logger: Any) -> bool:
    """The ``thread_priority`` parameter: SCHED_FIFO at ``priority`` (1..99) for every thread
    of this process (the executor's and the middleware's), like ros2_control's
    ``thread_priority``; 0 leaves the scheduling alone. Without the permission (root,
    CAP_SYS_NICE or an rtprio limit) it logs a warning and returns False: the node runs on."""
    if priority <= 0:
        return False
    try:
        for task in os.listdir("/proc/self/task"):
            os.sched_setscheduler(int(task), os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as error:
        logger.warning(f"thread_priority {priority}: SCHED_FIFO refused ({error}); running "
                       f"with normal scheduling (needs root, CAP_SYS_NICE or an rtprio limit)")
        return False
    return True


def _option(node: Node, name: str, default: Any) -> Any:
    return node.get_parameter(name).value if node.has_parameter(name) else default


def _fatal(node: Node | None, name: str, message: str) -> None:
    logger = node.get_logger() if node is not None else rclpy.logging.get_logger(name)
    logger.fatal(message)


class _StopRequest:
    """SIGINT/SIGTERM handler: sets a flag and wakes the executor through a guard condition.

    Nothing is raised asynchronously (a KeyboardInterrupt can land inside rclpy and leave
    half-built objects that complain at exit); the spin loop sees the flag and returns.
    """

    def __init__(self) -> None:
        self.requested = False
        self.guard = None

    def __call__(self, signum: int, frame: Any) -> None:
        self.requested = True
        if self.guard is not None:
            self.guard.trigger()


def run(node_factory: Callable[[], Node], name: str, args: list[str] | None = None) -> int:
    """Init, build (``node_factory()`` then ``node.setup()``), spin, and shut down cleanly.

    Returns the exit status: 0 after SIGINT/SIGTERM (the spin loop stops after the callback in
    progress, then the node is destroyed and ROS shut down, in that order); 2 when
    the node's parameters (or the LQ design they give) are invalid, 1 when ROS could not
    start; in the last two cases one line on stderr says why, with no traceback.
    """
    try:
        # Our own SIGINT/SIGTERM handling, not rclpy's: rclpy's handler shuts the context down
        # from another thread while the executor may be taking a message, which raised a
        # RuntimeError or crashed (SIGSEGV) in about 1 of 6 stops here.
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        stop = _StopRequest()
        signal.signal(signal.SIGINT, stop)  # also when started with SIGINT ignored (&)
        signal.signal(signal.SIGTERM, stop)
    except Exception as error:  # e.g. an unreadable --params-file: rcl says why in one line
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        print(f"[FATAL] [{name}]: could not start ROS: {first}", file=sys.stderr)
        return 1
    node: Node | None = None
    executor = None
    status = 0
    try:
        node = node_factory()
        try:
            node.setup()
        except (ParameterError, LqDesignError) as error:
            _fatal(node, name, str(error))
            return 2
        kind = _option(node, "executor", "single")
        executor = make_executor(kind)
        executor.add_node(node)
        set_thread_priority(_option(node, "thread_priority", 0), node.get_logger())
        if kind == "events":
            while not stop.requested and rclpy.ok():
                executor.spin_once(timeout_sec=EVENTS_STOP_POLL)
        else:
            stop.guard = node.create_guard_condition(lambda: None)
            while not stop.requested and rclpy.ok():
                executor.spin_once()
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except ParameterError as error:
        _fatal(node, name, str(error))
        status = 2
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not break cleanup
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if executor is not None:
            try:
                executor.shutdown()
            except Exception:  # best effort: the context may already be shut down
                pass
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
