"""The simulator and the three onboard nodes on simulated time, in lockstep.

    ros2 launch coni_tracker sim.launch.py [params_file:=my_params.yaml] [scenario:=low_dynamic]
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
    sim_time = {'use_sim_time': True}
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS parameters of all nodes'),
        DeclareLaunchArgument('scenario', default_value='high_dynamic',
                              description='shipped scenario name or scenario YAML path'),
        Node(package='coni_tracker', executable='imu_preprocessor_node',
             name='imu_preprocessor', parameters=[params, sim_time], output='screen'),
        Node(package='coni_tracker', executable='ukf_node', name='ukf',
             parameters=[params, sim_time], output='screen'),
        Node(package='coni_tracker', executable='mpc_node', name='mpc',
             parameters=[params, {'use_sim_time': True, 'lockstep': True}], output='screen'),
        Node(package='coni_tracker', executable='sim_node', name='sim',
             parameters=[params, {'scenario': LaunchConfiguration('scenario'),
                                  'mode': 'lockstep'}], output='screen'),
    ])
