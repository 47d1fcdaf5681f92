"""The simulator and the onboard nodes on simulated time.

    ros2 launch coni_tracker sim.launch.py [params_file:=my_params.yaml] [scenario:=low_dynamic]
                                           [mode:=lockstep|realtime] [composed:=true|false]
                                           [namespace:=uav1]

`mode:=lockstep` (default): the simulator waits for each step's setpoint (results independent
of the machine's load); `realtime`: it paces simulated time by the wall clock. The settings of
each mode are config/launch/sim_<mode>.yaml. `namespace:=uav1` puts the simulator and the
onboard nodes under /uav1 (the simulated UGV's topics stay global). A scenario of several UAVs
(`uavs:`, e.g. scenario:=two_uavs) gets one onboard stack per UAV NAME under /NAME (below the
namespace), each with its own reference (`coni_tracker.tools.launcher.uav_stacks`).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    GroupAction,
    IncludeLaunchDescription,
    OpaqueFunction,
)
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _onboard_stacks(context, share: str):
    """One include of onboard.launch.py per UAV stack of the scenario, each in a scoped group
    (an include's arguments would otherwise set the launch configurations after it, the
    simulator's namespace among them)."""
    from coni_tracker.tools.launcher import uav_stacks
    settings = os.path.join(share, 'config', 'launch',
                            f'sim_{LaunchConfiguration("mode").perform(context)}.yaml')
    stacks = uav_stacks(LaunchConfiguration('scenario').perform(context), settings,
                        LaunchConfiguration('namespace').perform(context))
    return [GroupAction([IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(share, 'launch', 'onboard.launch.py')),
        launch_arguments={'params_file': LaunchConfiguration('params_file'),
                          'settings_file': str(uav_settings),
                          'composed': LaunchConfiguration('composed'),
                          'namespace': namespace}.items())])
            for namespace, uav_settings in stacks]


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
        OpaqueFunction(function=_onboard_stacks, args=[share]),
        Node(package='coni_tracker', executable='sim_node', name='sim',
             namespace=LaunchConfiguration('namespace'),
             parameters=[params, settings, {'scenario': LaunchConfiguration('scenario')}],
             output='screen'),
    ])
