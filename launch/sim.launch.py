"""The simulator and the onboard nodes on simulated time.

    ros2 launch coni_tracker sim.launch.py [params_file:=my_params.yaml] [scenario:=low_dynamic]
                                           [mode:=lockstep|realtime] [composed:=true|false]
                                           [namespace:=uav1]

`mode:=lockstep` (default): the simulator waits for each step's setpoint (results independent
of the machine's load); `realtime`: it paces simulated time by the wall clock. The settings of
each mode are config/launch/sim_<mode>.yaml. `namespace:=uav1` puts the simulator and the
onboard nodes under /uav1 (the simulated UGV's topics stay global).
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
    params = LaunchConfiguration('params_file')
    settings = [os.path.join(share, 'config', 'launch', 'sim_'), LaunchConfiguration('mode'),
                '.yaml']
    return LaunchDescription([
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'ros_params.yaml'),
                              description='ROS parameters of all nodes'),
        DeclareLaunchArgument('scenario', default_value='high_dynamic',
                              description='shipped scenario name or scenario YAML path'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              choices=['lockstep', 'realtime'], description='simulator mode'),
        DeclareLaunchArgument('composed', default_value='true', choices=['true', 'false'],
                              description='one process for the three onboard nodes'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the nodes and their topics'),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(os.path.join(share, 'launch', 'onboard.launch.py')),
            launch_arguments={'params_file': params, 'settings_file': settings,
                              'composed': LaunchConfiguration('composed'),
                              'namespace': LaunchConfiguration('namespace')}.items()),
        Node(package='coni_tracker', executable='sim_node', name='sim',
             namespace=LaunchConfiguration('namespace'),
             parameters=[params, settings, {'scenario': LaunchConfiguration('scenario')}],
             output='screen'),
    ])
