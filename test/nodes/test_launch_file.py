"""The launch file and the packaging agree: it compiles, declares the documented arguments,
starts exactly the executables setup.py installs and names config files that exist and get
installed. (launch/launch_ros are not installed here, so the file is checked with ``ast``.)"""

from __future__ import annotations

import ast
import glob
import importlib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "launch" / "balance.launch.py"


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and ((isinstance(node.func, ast.Name) and node.func.id == name)
                 or (isinstance(node.func, ast.Attribute) and node.func.attr == name))]


def _keyword(call: ast.Call, name: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


def _setup_call() -> ast.Call:
    tree = ast.parse((REPO / "setup.py").read_text())
    (call,) = _calls(tree, "setup")
    return call


def console_scripts() -> dict[str, str]:
    entry_points = ast.literal_eval(_keyword(_setup_call(), "entry_points"))
    scripts = {}
    for line in entry_points["console_scripts"]:
        name, target = (part.strip() for part in line.split("="))
        scripts[name] = target
    return scripts


@pytest.fixture(scope="module")
def launch_tree() -> ast.Module:
    source = LAUNCH.read_text()
    compile(source, str(LAUNCH), "exec")  # a syntax error fails here
    return ast.parse(source)


def test_generate_launch_description_is_defined(launch_tree):
    functions = [n.name for n in launch_tree.body if isinstance(n, ast.FunctionDef)]
    assert "generate_launch_description" in functions


def test_launch_arguments(launch_tree):
    declared = {ast.literal_eval(call.args[0])
                for call in _calls(launch_tree, "DeclareLaunchArgument")}
    assert declared == {"namespace", "params_file", "use_setpoint", "setpoint_value", "engine",
                        "command_interface"}
    used = {ast.literal_eval(call.args[0]) for call in _calls(launch_tree, "LaunchConfiguration")}
    assert used == declared


def test_nodes_are_exactly_the_installed_executables(launch_tree):
    nodes = _calls(launch_tree, "Node")
    executables = {ast.literal_eval(_keyword(n, "executable")) for n in nodes}
    packages = {ast.literal_eval(_keyword(n, "package")) for n in nodes}
    installed = set(console_scripts()) - {"zmp_analysis", "demo"}  # tools, not nodes
    assert executables == installed == {"controller", "plant_simulator", "setpoint"}
    assert packages == {"zmp_balance"}
    for node in nodes:  # node names match the /**/<name> sections of the config
        assert ast.literal_eval(_keyword(node, "name")) == ast.literal_eval(
            _keyword(node, "executable"))
        assert _keyword(node, "namespace") is not None
    setpoint = next(n for n in nodes if ast.literal_eval(_keyword(n, "executable")) == "setpoint")
    assert _keyword(setpoint, "condition") is not None  # optional via use_setpoint


def test_config_files_named_by_the_launch_file_exist_and_are_installed(launch_tree):
    joins = _calls(launch_tree, "PathJoinSubstitution")
    assert joins
    installed = {Path(p).name for p in glob.glob(str(REPO / "config" / "*.yaml"))}
    for call in joins:
        parts = call.args[0].elts
        package = _calls(parts[0], "FindPackageShare")[0]
        assert ast.literal_eval(package.args[0]) == "zmp_balance"
        folder, name = (ast.literal_eval(p) for p in parts[1:])
        assert (REPO / folder / name).is_file()
        assert folder == "config" and name in installed
    data_files = ast.unparse(_keyword(_setup_call(), "data_files"))
    assert "glob('config/*.yaml')" in data_files and "glob('launch/*.py')" in data_files


def test_console_scripts_resolve_to_functions():
    scripts = console_scripts()
    assert set(scripts) == {"controller", "plant_simulator", "setpoint", "zmp_analysis", "demo"}
    for name, target in scripts.items():
        module, function = target.split(":")
        assert callable(getattr(importlib.import_module(module), function)), name


def test_package_xml_matches_setup_py():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "zmp_balance"
    setup = _setup_call()
    assert root.findtext("version") == ast.literal_eval(_keyword(setup, "version"))
    assert root.findtext("license") == "Apache-2.0"
    assert root.findtext("buildtool_depend") == "ament_python"
    assert root.find("export").findtext("build_type") == "ament_python"
    exec_depends = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "std_msgs", "sensor_msgs", "geometry_msgs", "diagnostic_msgs",
            "python3-numpy", "python3-scipy", "python3-yaml", "python3-matplotlib"} <= exec_depends
    assert (REPO / "resource" / "zmp_balance").is_file()
    cfg = (REPO / "setup.cfg").read_text()
    assert "script_dir=$base/lib/zmp_balance" in cfg
    assert "install_scripts=$base/lib/zmp_balance" in cfg


ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "sympy": "python3-sympy", "PIL": "python3-pil"}
"""Python module -> rosdep key, for the modules rosdep installs on a ROS 2 machine."""
PIP_NAMES = {"imageio_ffmpeg": "imageio-ffmpeg"}


def test_every_runtime_import_is_declared_for_rosdep_or_pip():
    """A ROS user runs `rosdep install` and `pip install -r requirements-extras.txt`: every
    third-party module the package imports must come from one of the two."""
    import sys

    imported: set[str] = set()
    for path in (REPO / "zmp_balance").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                imported.add(node.module.split(".")[0])
    third_party = {m for m in imported if m not in sys.stdlib_module_names and m != "zmp_balance"}
    root = ET.parse(REPO / "package.xml").getroot()
    exec_depends = {e.text for e in root.findall("exec_depend")}
    extras = {line.split("==")[0].strip().lower()
              for line in (REPO / "requirements-extras.txt").read_text().splitlines()
              if line.strip() and not line.startswith("#")}
    missing = sorted(m for m in third_party
                     if ROSDEP_KEYS.get(m, m) not in exec_depends
                     and PIP_NAMES.get(m, m).lower() not in extras)
    assert not missing, f"declare in package.xml or requirements-extras.txt: {missing}"
