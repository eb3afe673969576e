"""ament_python package zmp_balance (colcon build) that also installs with ``pip install -e .``.

Executables go to ``lib/zmp_balance/`` (setup.cfg) so ``ros2 run zmp_balance controller`` and
launch files find them; config and launch files go to ``share/zmp_balance/``. The robot
descriptions (``zmp_balance/robots/``) ship inside the package, where ``model_path`` finds them,
and in ``share/zmp_balance/robots/`` for ROS tools (``$(find-pkg-share zmp_balance)/robots``).
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "zmp_balance"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    package_data={f"{PACKAGE}.robots": ["*.xml", "*.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.py"))),
        (f"share/{PACKAGE}/robots", sorted(glob(f"{PACKAGE}/robots/*.xml")
                                            + glob(f"{PACKAGE}/robots/*.urdf"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="zmp_balance maintainers",
    maintainer_email="maintainers@example.com",
    description="ZMP feedback balance control of a humanoid (two-mass inverted pendulum, LQ "
                "servo with output weighting)",
    license="Apache-2.0",
    python_requires=">=3.11",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "controller = zmp_balance.nodes.controller:main",
            "plant_simulator = zmp_balance.nodes.plant_simulator:main",
            "setpoint = zmp_balance.nodes.setpoint:main",
            "zmp_analysis = zmp_balance.analysis.cli:main",
            "demo = zmp_balance.nodes.demo:main",
        ],
    },
)
