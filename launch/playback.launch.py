"""Play an MPI08 take as ROS 2 topics, optionally with RViz2 showing it.

    ros2 launch mpi08_ros playback.launch.py                   # the demo take, once
    ros2 launch mpi08_ros playback.launch.py rviz:=true        # with RViz2, looping
    ros2 launch mpi08_ros playback.launch.py params_file:=/path/to/my_playback.yaml

The node gets ``config/playback.yaml`` (or ``params_file``) and then ``loop``, which
overrides the file's ``loop``: it defaults to the value of ``rviz`` because RViz2 takes
seconds to start and the demo take lasts two. The shipped layouts (``config/mpi08.rviz``,
``config/foxglove_layout.json``) assume the default namespace and the world frame
``mpi08_world``: keep them when overriding parameters, or edit the layouts to match.
"""

from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    # Resolved when the launch runs (not when this file is loaded), so the defaults are
    # valid launch arguments and a missing package is reported by launch itself.
    share = FindPackageShare('mpi08_ros')
    params_file = LaunchConfiguration('params_file')
    rviz = LaunchConfiguration('rviz')
    rviz_config = LaunchConfiguration('rviz_config')
    loop = LaunchConfiguration('loop')
    use_sim_time = LaunchConfiguration('use_sim_time')

    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([share, 'config', 'playback.yaml']),
            description='ROS parameters file of the mpi08_playback node'),
        DeclareLaunchArgument(
            'rviz', default_value='false',
            description='also start RViz2 with rviz_config'),
        DeclareLaunchArgument(
            'rviz_config',
            default_value=PathJoinSubstitution([share, 'config', 'mpi08.rviz']),
            description='RViz2 config file'),
        DeclareLaunchArgument(
            'loop', default_value=rviz,
            description='start over after the last frame (overrides the params file; '
                        'default: the value of rviz)'),
        DeclareLaunchArgument(
            'use_sim_time', default_value='false',
            description='RViz2 follows /clock (set publish_clock: true in the params file)'),
        # RViz2 first: where rviz2 is not installed, launch fails on this action before the
        # playback node was started, so no playback process is left behind.
        Node(
            package='rviz2',
            executable='rviz2',
            name='rviz2',
            arguments=['-d', rviz_config],
            parameters=[{'use_sim_time': use_sim_time}],
            condition=IfCondition(rviz),
            output='screen'),
        Node(
            package='mpi08_ros',
            executable='playback',
            name='mpi08_playback',
            parameters=[params_file, {'loop': loop}],
            output='screen',
            emulate_tty=True),
    ])
