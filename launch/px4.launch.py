"""The three onboard nodes and the MAVLink bridge to PX4, on the system clock.

    ros2 launch coni_tracker px4.launch.py [params_file:=my_params.yaml]
                                           [bridge_params_file:=my_bridge.yaml]
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory('coni_tracker'), 'config')
    params = LaunchConfiguration('params_file')
    bridge_params = LaunchConfiguration('bridge_params_file')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=os.path.join(config, 'ros_params.yaml'),
                              description='ROS parameters of the onboard nodes'),
        DeclareLaunchArgument('bridge_params_file',
                              default_value=os.path.join(config, 'mavlink_bridge.yaml'),
                              description='parameters of the MAVLink bridge (url, thrust model)'),
        Node(package='coni_tracker', executable='imu_preprocessor_node',
             name='imu_preprocessor', parameters=[params], output='screen'),
        Node(package='coni_tracker', executable='ukf_node', name='ukf',
             parameters=[params], output='screen'),
        Node(package='coni_tracker', executable='mpc_node', name='mpc',
             parameters=[params, {'engagement': 'autopilot'}], output='screen'),
        Node(package='coni_tracker', executable='mavlink_bridge_node', name='mavlink_bridge',
             parameters=[bridge_params], output='screen'),
    ])
