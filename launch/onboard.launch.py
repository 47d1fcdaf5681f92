"""The onboard nodes (IMU preprocessor, UKF, MPC) on the system clock: one process by default.

    ros2 launch coni_tracker onboard.launch.py [params_file:=my_params.yaml] [composed:=false]
                                               [rt_priority:=N] [namespace:=uav1]

`composed:=true` (default) runs the three nodes in one process (`composed_node --no-sim`,
measurements and previews handed over in-process); `composed:=false` runs them as three
processes. `rt_priority:=N` runs their callbacks under SCHED_FIFO at priority N (the nodes'
--rt-priority; 0, the default: the normal policy). `settings_file` holds what a deployment
sets after the params file (sim.launch.py and px4.launch.py include this file with their
own). `namespace:=uav1` puts the nodes and their topics under /uav1 (docs/ros_interface.md:
what stays global).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

SEPARATE = (('imu_preprocessor_node', 'imu_preprocessor'), ('ukf_node', 'ukf'),
            ('mpc_node', 'mpc'))


def generate_launch_description():
    config = os.path.join(get_package_share_directory('coni_tracker'), 'config')
    composed = LaunchConfiguration('composed')
    parameters = [LaunchConfiguration('params_file'), LaunchConfiguration('settings_file')]
    rt = ['--rt-priority', LaunchConfiguration('rt_priority')]
    namespace = LaunchConfiguration('namespace')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=os.path.join(config, 'ros_params.yaml'),
                              description='ROS parameters of all nodes'),
        DeclareLaunchArgument('settings_file',
                              default_value=os.path.join(config, 'launch', 'onboard.yaml'),
                              description='the deployment\'s settings, applied after params_file'),
        DeclareLaunchArgument('composed', default_value='true', choices=['true', 'false'],
                              description='one process for the three nodes (false: three)'),
        DeclareLaunchArgument('rt_priority', default_value='0',
                              description='SCHED_FIFO priority of the callbacks (1..98; needs '
                                          'root, CAP_SYS_NICE or an rtprio limit; 0: normal)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the nodes and their topics (one per UAV)'),
        Node(package='coni_tracker', executable='composed_node', arguments=['--no-sim', *rt],
             namespace=namespace, parameters=parameters, output='screen',
             condition=IfCondition(composed)),
        *(Node(package='coni_tracker', executable=exe, name=name, namespace=namespace,
               parameters=parameters, arguments=rt, output='screen',
               condition=UnlessCondition(composed))
          for exe, name in SEPARATE),
    ])
