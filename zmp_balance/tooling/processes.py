"""Start and stop this package's nodes as separate processes (ROS-free).

Used by the demo, the benchmarks and the tests, in the launch_testing style: start the real
executable, wait for it through DDS (the caller's observer), stop it with SIGINT as ``ros2
launch`` does, and check that it exited cleanly.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["NodeProcess", "dds_environment", "repo_config", "config_path"]

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
"""The zmp_balance package directory."""


def dds_environment(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A process environment that keeps DDS discovery on this host, in ``domain_id``."""
    if not 0 <= domain_id <= 101:
        raise ValueError(f"ROS_DOMAIN_ID = {domain_id}: must be in 0..101")
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def repo_config(name: str = "zmp_balance.yaml") -> Path:
    """``config/<name>`` of a source checkout or an editable install."""
    return PACKAGE_ROOT.parent / "config" / name


def config_path(name: str = "zmp_balance.yaml") -> Path:
    """A config file shipped with the package: the ament share directory when installed by
    colcon, else the source checkout's ``config/``."""
    try:
        from ament_index_python.packages import get_package_share_directory

        shared = Path(get_package_share_directory("zmp_balance")) / "config" / name
        if shared.is_file():
            return shared
    except Exception:
        pass
    path = repo_config(name)
    if not path.is_file():
        raise FileNotFoundError(f"config file '{name}' not found (looked in {path.parent})")
    return path


@dataclass
class NodeProcess:
    """One node as a child process: ``python -m zmp_balance.nodes.<node> --ros-args ...``."""

    node: str
    ros_args: Sequence[str] = ()
    env: Mapping[str, str] | None = None
    log_dir: Path | None = None
    executable: Sequence[str] | None = None
    process: subprocess.Popen | None = field(default=None, init=False)
    _stdout: Path | None = field(default=None, init=False)
    _stderr: Path | None = field(default=None, init=False)

    def start(self) -> NodeProcess:
        log_dir = Path(self.log_dir or tempfile.mkdtemp(prefix=f"zmp_{self.node}_"))
        log_dir.mkdir(parents=True, exist_ok=True)
        tag = self.node.replace("/", "_")
        self._stdout, self._stderr = log_dir / f"{tag}.out", log_dir / f"{tag}.err"
        command = list(self.executable or [sys.executable, "-m", f"zmp_balance.nodes.{self.node}"])
        if self.ros_args:
            command += ["--ros-args", *self.ros_args]
        with open(self._stdout, "wb") as out, open(self._stderr, "wb") as err:
            self.process = subprocess.Popen(
                command, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                env=dict(self.env) if self.env is not None else None)
        return self

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, wait; SIGKILL after ``timeout`` (and return -9). Returns the exit status."""
        if self.process is None:
            raise RuntimeError(f"{self.node} was never started")
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode

    def kill(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait()

    @property
    def stdout(self) -> str:
        return self._stdout.read_text(errors="replace") if self._stdout else ""

    @property
    def stderr(self) -> str:
        return self._stderr.read_text(errors="replace") if self._stderr else ""

    def exited_cleanly(self) -> bool:
        """Exit status 0 and no Python traceback on stderr."""
        return (self.process is not None and self.process.returncode == 0
                and "Traceback" not in self.stderr)
