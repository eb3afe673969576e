"""Harness for tests that run the package's nodes as real processes over DDS.

launch_testing style without launch_testing: each node is a separate process (``python -m
zmp_balance.nodes.<node> --ros-args ...``, :class:`zmp_balance.tooling.processes.NodeProcess`) with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the run's ROS_DOMAIN_ID;
an in-test :class:`Observer` node (its own rclpy Context and executor thread) waits for topics
and messages (never a fixed sleep as readiness), collects messages, publishes, calls services
and sets parameters. At teardown :class:`Launcher` stops every process with SIGINT, as ``ros2
launch`` does, and asserts a clean exit: status 0 and no "Traceback" on stderr.

Fixtures (bind them in a test module: ``launcher = ros_harness.launcher`` etc., which keeps
ruff's F811 quiet, or list the module in ``pytest_plugins``):

* ``domain_id`` (module): the run's ROS_DOMAIN_ID (:data:`RUN_DOMAIN`). Every fixture that
  starts ROS depends on it, and it fails (before anything starts) any test of the module that
  uses it without the ``dds`` mark, so ``-m "not dds"`` never starts a node or a context.
* ``observer`` (function): an :class:`Observer` on that domain.
* ``launcher`` (function): a :class:`Launcher` whose processes are stopped and checked at the
  end of the test.

"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

from zmp_balance.tooling.processes import NodeProcess, dds_environment

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config" / "zmp_balance.yaml"
ALTERNATE_CONFIG = REPO / "config" / "alternate_gain.yaml"

DEFAULT_TIMEOUT = 20.0
"""Seconds to wait for a node to come up (Python start-up + design + DDS discovery)."""


def _run_domain() -> int:
    value = os.environ.get("ROS_DOMAIN_ID", "")
    if not value:  # nobody chose one: a domain of this run's own, as scripts/dds_env.sh does
        return 30 + os.getpid() % 70
    domain = int(value)
    if not 0 <= domain <= 101:
        raise ValueError(f"ROS_DOMAIN_ID = {value}: must be in 0..101 (Fast DDS on Linux)")
    return domain


RUN_DOMAIN = _run_domain()
"""The ROS_DOMAIN_ID of every DDS test of this run: the caller's (scripts/test.sh picks one per
run), used as it is. Tests of one run take turns on it (each stops its processes at
teardown); two runs on one machine keep apart by their own domains. Never written into
``os.environ``: node processes get it in their environment, observers in ``rclpy.init``."""


def node_environment(domain_id: int, extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment of a node process: local DDS discovery, ``domain_id``, this checkout on
    PYTHONPATH (so the processes run the code under test without an install)."""
    env = dds_environment(domain_id)
    path = env.get("PYTHONPATH", "")
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + path if path else "")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    if extra:
        env.update(extra)
    return env


# --------------------------------------------------------------------------------------------
# Processes


class Launcher:
    """Starts node processes and, at :meth:`shutdown`, stops them and checks their exits."""

    def __init__(self, domain_id: int, log_dir: Path) -> None:
        self.domain_id = domain_id
        self.log_dir = Path(log_dir)
        self.processes: list[tuple[NodeProcess, bool]] = []
        self._stopped: set[int] = set()

    def start(self, node: str, *ros_args: str, namespace: str | None = None,
              params_file: Path | str | None = CONFIG,
              parameters: Mapping[str, Any] | None = None, env: Mapping[str, str] | None = None,
              expect_failure: bool = False) -> NodeProcess:
        """Start ``zmp_balance.nodes.<node>`` with ``--params-file`` (unless None),
        ``parameters`` as a second parameter file, ``-r __ns:=<namespace>`` and ``ros_args``.

        Use ``parameters`` (not ``-p``) to override a key of ``params_file``: ROS 2 gives a
        file's node-specific section (``/**/controller``) precedence over ``-p`` (a ``/**``
        override), whereas a later file wins. ``expect_failure``: the test checks the exit
        itself (e.g. a bad parameter); teardown then only makes sure the process is gone."""
        tag = f"{(namespace or '').strip('/').replace('/', '_')}_{node}".strip("_")
        log_dir = self.log_dir / f"{len(self.processes):02d}_{tag}"
        args: list[str] = []
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        if parameters:
            log_dir.mkdir(parents=True, exist_ok=True)
            overlay = log_dir / "parameters.yaml"
            write_parameter_file(overlay, node, parameters)
            args += ["--params-file", str(overlay)]
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        args += list(ros_args)
        process = NodeProcess(node, args, node_environment(self.domain_id, env), log_dir)
        process.start()
        self.processes.append((process, expect_failure))
        return process

    def wait_exit(self, process: NodeProcess, timeout: float = DEFAULT_TIMEOUT) -> int:
        """Wait until ``process`` exits on its own; its exit status."""
        assert process.process is not None
        return process.process.wait(timeout)

    def stop(self, process: NodeProcess, timeout: float = 10.0) -> int:
        """SIGINT ``process`` now (teardown still checks that it exited cleanly)."""
        status = process.stop(timeout)
        self._stopped.add(id(process))
        return status

    def shutdown(self, check: bool = True) -> list[str]:
        """SIGINT every process (newest first); returns the problems (and asserts none if
        ``check``): a non-zero status or a traceback of a process that should have run."""
        problems = []
        for process, expect_failure in reversed(self.processes):
            was_running = process.running or id(process) in self._stopped
            status = process.stop()
            if expect_failure:
                continue
            if not was_running:
                problems.append(f"{process.node} had exited before teardown with status "
                                f"{status}: {tail(process.stderr)}")
            elif status != 0 or "Traceback" in process.stderr:
                problems.append(f"{process.node} did not exit cleanly on SIGINT (status "
                                f"{status}): {tail(process.stderr)}")
        self.processes.clear()
        self._stopped.clear()
        if check:
            assert not problems, "\n".join(problems)
        return problems


def write_parameter_file(path: Path, node: str, parameters: Mapping[str, Any]) -> Path:
    """A ROS 2 parameter file with section ``/**/<node>``; dotted names become nested keys."""
    import yaml

    tree: dict[str, Any] = {}
    for name, value in parameters.items():
        branch = tree
        *parents, leaf = name.split(".")
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = value
    Path(path).write_text(yaml.safe_dump({f"/**/{node}": {"ros__parameters": tree}}))
    return Path(path)


def tail(text: str, lines: int = 8) -> str:
    return " | ".join(text.strip().splitlines()[-lines:])


# --------------------------------------------------------------------------------------------
# The observer node


class Collector:
    """Messages of one subscription with their arrival times (monotonic), thread-safe."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self._items: list[tuple[float, Any]] = []
        self._cond = threading.Condition()
        self.subscription = None

    def _add(self, msg: Any) -> None:
        with self._cond:
            self._items.append((time.monotonic(), msg))
            self._cond.notify_all()

    @property
    def count(self) -> int:
        with self._cond:
            return len(self._items)

    def items(self) -> list[tuple[float, Any]]:
        with self._cond:
            return list(self._items)

    def messages(self) -> list[Any]:
        return [m for _, m in self.items()]

    def latest(self) -> Any | None:
        with self._cond:
            return self._items[-1][1] if self._items else None

    def clear(self) -> None:
        with self._cond:
            self._items.clear()

    def wait_for(self, predicate: Callable[[list[tuple[float, Any]]], bool] | None = None,
                 timeout: float = DEFAULT_TIMEOUT, count: int = 1,
                 processes: Sequence[NodeProcess] = (), what: str = "") -> list[tuple[float, Any]]:
        """Block until ``predicate(items)`` (default: at least ``count`` messages; a predicate
        is only asked once there is a message); fails early with the process's stderr when one
        of ``processes`` died. Returns the items."""
        if predicate is None:
            def check(items):
                return len(items) >= count
        else:
            def check(items):
                return bool(items) and predicate(items)
        deadline = time.monotonic() + timeout
        with self._cond:
            while not check(self._items):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    pytest.fail(f"timed out after {timeout:g} s waiting on {self.topic}"
                                f"{': ' + what if what else ''} ({len(self._items)} messages)")
                _check_alive(processes)
                self._cond.wait(min(remaining, 0.1))
            return list(self._items)


def _check_alive(processes: Iterable[NodeProcess]) -> None:
    for process in processes:
        if process.process is not None and process.process.poll() is not None:
            pytest.fail(f"{process.node} exited with status {process.process.returncode}: "
                        f"{tail(process.stderr)}")


class Observer:
    """An rclpy node of the test process in its own Context, spun in a background thread."""

    def __init__(self, domain_id: int, name: str = "test_observer") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        # DDS reads the discovery range when the participant is created (rclpy.init below);
        # the domain goes to rclpy.init itself.
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self._rclpy = rclpy
        self.domain_id = domain_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f"{name}_spin", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    # -- topics ------------------------------------------------------------------------

    def collect(self, msg_type: type, topic: str, qos: Any = None) -> Collector:
        """Subscribe and collect. Default QoS: reliable depth 1000, which matches this
        package's (reliable) publishers and keeps every message."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        collector = Collector(topic)
        profile = qos if qos is not None else QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        collector.subscription = self.node.create_subscription(msg_type, topic, collector._add,
                                                               profile)
        return collector

    def publisher(self, msg_type: type, topic: str, qos: Any = 10):
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_for(self, predicate: Callable[[], bool], timeout: float = DEFAULT_TIMEOUT,
                 what: str = "condition", processes: Sequence[NodeProcess] = ()) -> None:
        """Poll ``predicate`` (every 20 ms) until true; fail after ``timeout`` or when one of
        ``processes`` died."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
            _check_alive(processes)
            time.sleep(0.02)

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = DEFAULT_TIMEOUT,
                            processes: Sequence[NodeProcess] = ()) -> None:
        self.wait_for(lambda: self.node.count_publishers(topic) >= count, timeout,
                      f"{count} publisher(s) on {topic}", processes)

    def wait_for_match(self, collector: Collector, count: int = 1,
                       timeout: float = DEFAULT_TIMEOUT,
                       processes: Sequence[NodeProcess] = ()) -> None:
        """Until ``collector``'s subscription is matched with ``count`` publishers (DDS
        discovery done both ways): only then does "no message" mean nothing was sent."""
        self.wait_for(lambda: collector.subscription.get_publisher_count() >= count, timeout,
                      f"{count} matched publisher(s) on {collector.topic}", processes)

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = DEFAULT_TIMEOUT,
                             processes: Sequence[NodeProcess] = ()) -> None:
        self.wait_for(lambda: self.node.count_subscribers(topic) >= count, timeout,
                      f"{count} subscriber(s) on {topic}", processes)

    def topic_names(self) -> set[str]:
        return {name for name, _ in self.node.get_topic_names_and_types()}

    # -- services and parameters ---------------------------------------------------------

    def call(self, srv_type: type, name: str, request: Any, timeout: float = DEFAULT_TIMEOUT,
             processes: Sequence[NodeProcess] = ()) -> Any:
        client = self.node.create_client(srv_type, name)
        try:
            self.wait_for(lambda: client.service_is_ready(), timeout, f"service {name}",
                          processes)
            future = client.call_async(request)
            self.wait_for(future.done, timeout, f"a response from {name}", processes)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node: str, values: Mapping[str, Any],
                       timeout: float = DEFAULT_TIMEOUT, processes: Sequence[NodeProcess] = ()
                       ) -> list[Any]:
        """``<node>/set_parameters`` with ``values``; the list of SetParametersResult."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return list(self.call(SetParameters, f"{node}/set_parameters", request, timeout,
                              processes).results)

    def get_parameters(self, node: str, names: Sequence[str], timeout: float = DEFAULT_TIMEOUT,
                       processes: Sequence[NodeProcess] = ()) -> dict[str, Any]:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        request = GetParameters.Request(names=list(names))
        response = self.call(GetParameters, f"{node}/get_parameters", request, timeout,
                             processes)
        return {n: parameter_value_to_python(v) for n, v in zip(names, response.values,
                                                                 strict=True)}

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)


def stamp(msg: Any) -> float:
    """A stamped message's header stamp in seconds."""
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def stamp_key(msg: Any) -> tuple[int, int]:
    """A stamped message's header stamp, exactly (to pair messages of one tick)."""
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def point(x: float, frame_id: str = "base_footprint") -> Any:
    """A geometry_msgs/PointStamped at ``x`` (a ZMP reference or measurement)."""
    from geometry_msgs.msg import PointStamped

    msg = PointStamped()
    msg.header.frame_id = frame_id
    msg.point.x = x
    return msg


def diagnostic_values(msg: Any) -> dict[str, str]:
    """key → value of the first status of a DiagnosticArray."""
    return {kv.key: kv.value for kv in msg.status[0].values} if msg.status else {}


def parse_gain(text: str) -> list[list[float]]:
    """The ``gain_K`` diagnostics value "[[k11, ...], [k21, ...]]" as nested lists."""
    import ast

    value = ast.literal_eval(text)
    return [[float(x) for x in row] for row in value]


# --------------------------------------------------------------------------------------------
# Fixtures


def unmarked_users(request: pytest.FixtureRequest, fixture: str = "domain_id") -> list[str]:
    """Tests of the requesting module, selected in this session, that use ``fixture`` (directly
    or through another fixture) and lack the ``dds`` mark."""
    module = request.node.path
    return [item.nodeid for item in request.session.items
            if getattr(item, "path", None) == module
            and fixture in getattr(item, "fixturenames", ())
            and item.get_closest_marker("dds") is None]


@pytest.fixture(scope="module")
def domain_id(request: pytest.FixtureRequest) -> int:
    unmarked = unmarked_users(request)
    if unmarked:  # fail before any process or context starts
        pytest.fail(f"these tests start ROS (through domain_id) but lack @pytest.mark.dds, so "
                    f"-m 'not dds' would run them: {', '.join(unmarked)}", pytrace=False)
    return RUN_DOMAIN


@pytest.fixture
def observer(domain_id: int):
    obs = Observer(domain_id)
    try:
        yield obs
    finally:
        obs.close()


@pytest.fixture
def launcher(domain_id: int, tmp_path: Path):
    nodes = Launcher(domain_id, tmp_path / "logs")
    try:
        yield nodes
    finally:
        nodes.shutdown(check=True)
