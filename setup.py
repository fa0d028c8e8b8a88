"""ament_python package radarpose_ros (colcon on a ROS install; pip -e in .venv)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "radarpose_ros"

# One console script per node: `ros2 run radarpose_ros <name>` on a ROS install.
NODES = {
    "adc_test_pattern": "radarpose_ros.nodes.adc_test_pattern:main",
    "adc_monitor": "radarpose_ros.nodes.adc_monitor:main",
    "dca1000_ingest": "radarpose_ros.nodes.dca1000_ingest:main",
    "range_doppler": "radarpose_ros.nodes.range_doppler:main",
    "mvdr_pointcloud": "radarpose_ros.nodes.mvdr_pointcloud:main",
    "pose_inference": "radarpose_ros.nodes.pose_inference:main",
    "sim_ground_truth": "radarpose_ros.nodes.sim_ground_truth:main",
    "gt_labeller": "radarpose_ros.nodes.gt_labeller:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.cfg") + glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/models", glob("config/models/*")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="radarpose_ros maintainers",
    maintainer_email="dev@radarpose.org",
    description="Live 3D human pose estimation from TI AWR1843 mmWave radar on ROS 2.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in NODES.items()]
        + ["radarpose = radarpose_ros.cli:main"],
    },
)
