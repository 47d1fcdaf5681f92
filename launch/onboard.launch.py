"""The three onboard nodes on the system clock (IMU and relative state from the vehicle).

    ros2 launch coni_tracker onboard.launch.py [params_file:=my_params.yaml]
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory('coni_tracker'), 'config',
                                  'ros_params.yaml')
    params = LaunchConfiguration('params_file')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS parameters of all nodes'),
        Node(package='coni_tracker', executable='imu_preprocessor_node',
             name='imu_preprocessor', parameters=[params], output='screen'),
        Node(package='coni_tracker', executable='ukf_node', name='ukf',
             parameters=[params], output='screen'),
        Node(package='coni_tracker', executable='mpc_node', name='mpc',
             parameters=[params], output='screen'),
    ])
