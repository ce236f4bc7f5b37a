"""ament_python packaging for spherical_vpc_ros (ros2/demos demo_nodes_py layout)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "spherical_vpc_ros"

# Ranges, not pins: the lower bounds are Ubuntu 24.04's apt versions where apt has the package
# (numpy, scipy, PyYAML, matplotlib, tqdm) and the oldest tested otherwise — exactly
# requirements-min.txt, which `make test-min` tests. OpenCV is not listed: apt's
# python3-opencv and pip's opencv-python-headless are different distributions of one cv2.
RUNTIME_REQUIRES = [
    "numpy>=1.26.4,<3",
    "scipy>=1.11.4",
    "PyYAML>=6.0.1",
    "matplotlib>=3.6.3",
    "tqdm>=4.66.2",
    "casadi>=3.7.0,<4",
    "numba>=0.59.1",
    "dask>=2024.8.0",
    "distributed>=2024.8.0",
    "pyarrow>=16.1.0",
    "mcap>=1.2.1",
    "rosbags>=0.10.4",
    "pymavlink>=2.4.41",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/profiles", glob("config/profiles/*.yaml")),
        (f"share/{PACKAGE}/config/rviz", glob("config/rviz/*.rviz")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools", *RUNTIME_REQUIRES],
    extras_require={"test": ["pytest", "hypothesis", "control", "filterpy"]},
    zip_safe=True,
    maintainer="spherical_vpc_ros developers",
    maintainer_email="dev@spherical-vpc-ros.invalid",
    description="Spherical visual predictive control for single-point collision avoidance.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            f"vpc_avoider = {PACKAGE}.nodes.vpc_avoider:main",
            f"feature_detector = {PACKAGE}.nodes.feature_detector:main",
            f"sphere_projector = {PACKAGE}.nodes.sphere_projector:main",
            f"state_estimator = {PACKAGE}.nodes.state_estimator:main",
            f"lateral_controller = {PACKAGE}.nodes.lateral_controller:main",
            f"bag_recorder = {PACKAGE}.nodes.bag_recorder:main",
            f"mavlink_bridge = {PACKAGE}.nodes.mavlink_bridge:main",
            f"svpc_sim_node = {PACKAGE}.nodes.sim_node:main",
            f"svpc_container = {PACKAGE}.nodes.container:main",
            f"svpc_launch = {PACKAGE}.nodes.launcher:main",
            f"svpc_sim = {PACKAGE}.sim.cli:main",
            f"svpc_replay = {PACKAGE}.bag.replay:main",
            f"svpc_play = {PACKAGE}.nodes.bag_player:main",
            f"svpc_reindex = {PACKAGE}.bag.reindex:main",
        ],
    },
)
