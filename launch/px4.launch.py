"""The onboard nodes and the MAVLink bridge to PX4, on the system clock.

    ros2 launch coni_tracker px4.launch.py [params_file:=my_params.yaml]
                                           [bridge_params_file:=my_bridge.yaml]
                                           [composed:=true|false] [rt_priority:=N]
                                           [namespace:=uav1]

The onboard settings are config/launch/px4.yaml (the MPC flies only while the autopilot flies
its setpoints); the bridge reads only bridge_params_file. `rt_priority:=N` runs the onboard
and the bridge callbacks under SCHED_FIFO at priority N (0, the default: the normal policy).
`namespace:=uav1` puts the whole stack, bridge included, under /uav1 (one per UAV).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('coni_tracker')
    config = os.path.join(share, 'config')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=os.path.join(config, 'ros_params.yaml'),
                              description='ROS parameters of the onboard nodes'),
        DeclareLaunchArgument('bridge_params_file',
                              default_value=os.path.join(config, 'mavlink_bridge.yaml'),
                              description='parameters of the MAVLink bridge (url, thrust model)'),
        DeclareLaunchArgument('composed', default_value='true', choices=['true', 'false'],
                              description='one process for the three onboard nodes'),
        DeclareLaunchArgument('rt_priority', default_value='0',
                              description='SCHED_FIFO priority of the onboard and bridge '
                                          'callbacks (1..98; 0: the normal policy)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the stack and its topics (one per UAV)'),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(os.path.join(share, 'launch', 'onboard.launch.py')),
            launch_arguments={'params_file': LaunchConfiguration('params_file'),
                              'settings_file': os.path.join(config, 'launch', 'px4.yaml'),
                              'composed': LaunchConfiguration('composed'),
                              'rt_priority': LaunchConfiguration('rt_priority'),
                              'namespace': LaunchConfiguration('namespace')}.items()),
        Node(package='coni_tracker', executable='mavlink_bridge_node', name='mavlink_bridge',
             namespace=LaunchConfiguration('namespace'),
             parameters=[LaunchConfiguration('bridge_params_file')],
             arguments=['--rt-priority', LaunchConfiguration('rt_priority')], output='screen'),
    ])
