"""The package builds with colcon as an ament_python package, and every executable resolves
the way ``ros2 run zmp_balance <exe>`` resolves it (ament index package prefix, then
``lib/zmp_balance/<exe>``) and starts from that install, talking over DDS."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ros_harness

from zmp_balance.tooling.processes import NodeProcess, dds_environment

REPO = Path(__file__).resolve().parents[2]
EXECUTABLES = ("controller", "plant_simulator", "setpoint", "zmp_analysis", "demo")
DOMAIN_ID = ros_harness.RUN_DOMAIN

pytestmark = [pytest.mark.dds, pytest.mark.slow]


def _colcon() -> str:
    candidate = Path(sys.executable).parent / "colcon"
    found = str(candidate) if candidate.exists() else shutil.which("colcon")
    if found is None:
        pytest.fail("colcon is not installed (requirements-dev.txt pins colcon-common-extensions)")
    return found


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    """A colcon workspace holding a copy of the package source, built and installed."""
    workspace = tmp_path_factory.mktemp("colcon_ws")
    source = workspace / "src" / "zmp_balance"
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                           cwd=REPO, check=True, capture_output=True, text=True).stdout.split()
    for name in files:
        if (REPO / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, source / name)
    result = subprocess.run(
        [_colcon(), "--log-base", str(workspace / "log"), "build", "--base-paths",
         str(workspace / "src"), "--build-base", str(workspace / "build"), "--install-base",
         str(workspace / "install"), "--event-handlers", "console_cohesion+"],
        cwd=workspace, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout}\n{result.stderr}"
    assert "zmp_balance" in result.stdout
    return workspace / "install"


def _installed_env(install: Path) -> dict[str, str]:
    prefix = install / "zmp_balance"
    site = next(prefix.glob("lib/python3*/site-packages"))
    env = dds_environment(DOMAIN_ID)
    # colcon's setup scripts set these from a ROS underlay; without one we set them ourselves.
    env["AMENT_PREFIX_PATH"] = str(prefix)
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _ros2_run_path(env: dict[str, str], executable: str) -> Path:
    """What ``ros2 run zmp_balance <executable>`` would execute (ros2run's lookup)."""
    code = ("from ament_index_python.packages import get_package_prefix; "
            "print(get_package_prefix('zmp_balance'))")
    prefix = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                            capture_output=True, text=True).stdout.strip().splitlines()[-1]
    return Path(prefix) / "lib" / "zmp_balance" / executable


def test_install_layout_is_an_ament_package(install: Path) -> None:
    share = install / "zmp_balance" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "zmp_balance").is_file()
    assert (share / "zmp_balance" / "package.xml").is_file()
    assert (share / "zmp_balance" / "config" / "zmp_balance.yaml").is_file()
    assert (share / "zmp_balance" / "launch" / "balance.launch.py").is_file()


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_executable_resolves_like_ros2_run(install: Path, executable: str) -> None:
    env = _installed_env(install)
    path = _ros2_run_path(env, executable)
    assert path.is_file(), f"{path} missing; lib/zmp_balance holds " \
        f"{sorted(p.name for p in path.parent.glob('*'))}"
    assert os.access(path, os.X_OK)
    assert str(path).startswith(str(install))


def test_installed_zmp_analysis_runs_from_the_install(install: Path) -> None:
    env = _installed_env(install)
    result = subprocess.run([str(_ros2_run_path(env, "zmp_analysis")), "design", "--json"],
                            env=env, capture_output=True, text=True, timeout=60, cwd=install)
    assert result.returncode == 0, result.stderr
    design = json.loads(result.stdout)
    assert len(design["K"]) == 2 and all(len(row) == 6 for row in design["K"])
    # Outside the checkout, so the current directory cannot shadow the install.
    code = "import zmp_balance; print(zmp_balance.__file__)"
    where = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True, cwd=install).stdout
    assert str(install) in where, f"the installed package was not the one imported: {where}"


def test_installed_nodes_close_the_loop_over_dds(install: Path, tmp_path: Path) -> None:
    """plant_simulator, controller and setpoint started from their ros2-run paths talk."""
    import rclpy
    from geometry_msgs.msg import PointStamped
    from std_msgs.msg import Float64MultiArray

    env = _installed_env(install)
    params = install / "zmp_balance" / "share" / "zmp_balance" / "config" / "zmp_balance.yaml"
    procs = [NodeProcess(exe, ["--params-file", str(params), *extra], env, tmp_path,
                         executable=[str(_ros2_run_path(env, exe))])
             for exe, extra in (("plant_simulator", []), ("controller", []),
                                ("setpoint", ["-p", "value:=0.05"]))]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # read when DDS starts
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    node = rclpy.create_node("colcon_check_observer", context=context)
    seen: dict[str, int] = {"cmd": 0, "ref": 0}
    node.create_subscription(Float64MultiArray, "joint_acceleration_command",
                             lambda _m: seen.__setitem__("cmd", seen["cmd"] + 1), 10)
    node.create_subscription(PointStamped, "zmp/reference",
                             lambda _m: seen.__setitem__("ref", seen["ref"] + 1), 10)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        for proc in procs:
            proc.start()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and (seen["cmd"] < 20 or seen["ref"] < 2):
            executor.spin_once(timeout_sec=0.1)
            for proc in procs:
                assert proc.running, f"{proc.node} died:\n{proc.stderr}"
        assert seen["cmd"] >= 20 and seen["ref"] >= 2, f"no closed loop: {seen}"
    finally:
        for proc in reversed(procs):
            proc.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    for proc in procs:
        assert proc.exited_cleanly(), f"{proc.node}: status {proc.process.returncode}\n" \
                                      f"{proc.stderr}"
