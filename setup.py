"""deploy_ros: an ament_python package (colcon / `ros2 run`) that pip can also install."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "deploy_ros"

# Node executables: `ros2 run deploy_ros <name>` (setup.cfg installs them under lib/deploy_ros/).
NODES = (
    "sequencer",
    "hairpin_actuator",
    "coil_mechanism",
    "predictor",
    "monitor",
    "structure_simulator",
    "recorder",
    "lifecycle_manager",
)

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, PACKAGE + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*.yaml"))),
    ],
    # Dependencies are declared in package.xml (rosdep) and pinned in requirements.lock (pip).
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="deploy_ros maintainers",
    maintainer_email="deploy-ros@example.com",
    description="Sequencer, predictor and monitor for staged deployment of thin-shell structures",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": ["deploy-ros = deploy_ros.cli.main:main"]
        + [f"{name} = {PACKAGE}.nodes.{name}:main" for name in NODES],
    },
)
