"""ament_python package coni_tracker: also a plain pip-installable Python package."""
from glob import glob

from setuptools import setup

PACKAGE = 'coni_tracker'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=[PACKAGE, f'{PACKAGE}.nodes', f'{PACKAGE}.px4', f'{PACKAGE}.tools', 'sim_bridge'],
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/scenarios', glob('config/scenarios/*.yaml')),
        (f'share/{PACKAGE}/config/launch', glob('config/launch/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
    ],
    python_requires='>=3.10',
    install_requires=[
        'numpy>=1.24',
        'scipy>=1.10',
        'osqp>=1.0',
        'pymavlink>=2.4',
        'rosbags>=0.11',
        'mcap>=1.1',            # coni-tracker-analyze: reindex of a bag whose recorder was killed
        'pyyaml>=6.0',
        'matplotlib>=3.7',
        'tqdm>=4.60',
        'threadpoolctl>=3.0',
        'dask[distributed]>=2024.1',   # coni-tracker-campaign
    ],
    extras_require={
        'ros': [
            'ros-jazzy-rclpy[fastrtps]',
            'ros-jazzy-sensor-msgs',
            'ros-jazzy-geometry-msgs',
            'ros-jazzy-nav-msgs',
            'ros-jazzy-std-msgs',
            'ros-jazzy-diagnostic-msgs',
            'ros-jazzy-rosgraph-msgs',
            'ros-jazzy-std-srvs',
            'ros-jazzy-visualization-msgs',
            'foxglove-sdk>=0.30',          # coni-tracker-demo --foxglove PORT
        ],
        # mcap-ros2-support: an independent check of the recorded bags; colcon: the build test;
        # filterpy: the reference the owned Kalman filters are checked against
        'test': ['pytest>=7', 'filterpy>=1.4.5', 'hypothesis>=6', 'ruff>=0.4',
                 'mcap-ros2-support>=0.5', 'colcon-core', 'colcon-ros', 'colcon-python-setup-py',
                 'websockets>=12'],
    },
    zip_safe=True,
    maintainer='coni_tracker maintainers',
    maintainer_email='maintainers@coni-tracker.dev',
    description='Non-inertial-frame UAV-over-UGV tracking: platform UKF + gain-scheduled MPC.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'coni-tracker-eval = coni_tracker.tools.eval:main',
            'coni-tracker-experiments = coni_tracker.tools.experiments:main',
            'coni-tracker-config = coni_tracker.tools.config_cli:main',
            'coni-tracker-demo = coni_tracker.tools.demo:main',
            'coni-tracker-analyze = coni_tracker.tools.analyze:main',
            'coni-tracker-launch = coni_tracker.tools.launcher:main',
            'coni-tracker-thrust-cal = coni_tracker.tools.thrust_cal:main',
            'coni-tracker-sitl = sim_bridge.sitl:main',
            'coni-tracker-campaign = coni_tracker.tools.campaign:main',
            # ROS 2 nodes (`ros2 run coni_tracker <name>`)
            'imu_preprocessor_node = coni_tracker.nodes.imu_preprocessor_node:main',
            'ukf_node = coni_tracker.nodes.ukf_node:main',
            'mpc_node = coni_tracker.nodes.mpc_node:main',
            'sim_node = sim_bridge.sim_node:main',
            'mavlink_bridge_node = coni_tracker.nodes.mavlink_bridge_node:main',
            'composed_node = coni_tracker.nodes.composed:main',
        ],
    },
)
