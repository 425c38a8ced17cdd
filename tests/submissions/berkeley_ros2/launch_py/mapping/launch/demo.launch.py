from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    # same args as the lab's demo.launch.xml, but y_num 30 so the map covers the hallway
    args = [
        DeclareLaunchArgument('fixed_frame', default_value='odom'),
        DeclareLaunchArgument('sensor_frame', default_value='base_link'),
        DeclareLaunchArgument('sensor_topic', default_value='/scan'),
        DeclareLaunchArgument('vis_topic', default_value='/vis/map'),
        DeclareLaunchArgument('occupied_update', default_value='0.7'),
        DeclareLaunchArgument('occupied_threshold', default_value='0.97'),
        DeclareLaunchArgument('free_update', default_value='0.3'),
        DeclareLaunchArgument('free_threshold', default_value='0.03'),
        DeclareLaunchArgument('x_num', default_value='25'),
        DeclareLaunchArgument('x_min', default_value='-10.0'),
        DeclareLaunchArgument('x_max', default_value='10.0'),
        DeclareLaunchArgument('y_num', default_value='30'),
        DeclareLaunchArgument('y_min', default_value='-10.0'),
        DeclareLaunchArgument('y_max', default_value='10.0'),
        DeclareLaunchArgument('random_downsample', default_value='0.1'),
    ]

    mapper = Node(
        package='mapping',
        executable='mapper',
        name='mapper',
        output='screen',
        parameters=[{
            'frames/sensor': LaunchConfiguration('sensor_frame'),
            'frames/fixed': LaunchConfiguration('fixed_frame'),
            'topics/sensor': LaunchConfiguration('sensor_topic'),
            'topics/vis': LaunchConfiguration('vis_topic'),
            'update/occupied': LaunchConfiguration('occupied_update'),
            'update/occupied_threshold': LaunchConfiguration('occupied_threshold'),
            'update/free': LaunchConfiguration('free_update'),
            'update/free_threshold': LaunchConfiguration('free_threshold'),
            'x/num': LaunchConfiguration('x_num'),
            'x/min': LaunchConfiguration('x_min'),
            'x/max': LaunchConfiguration('x_max'),
            'y/num': LaunchConfiguration('y_num'),
            'y/min': LaunchConfiguration('y_min'),
            'y/max': LaunchConfiguration('y_max'),
            'random_downsample': LaunchConfiguration('random_downsample'),
        }],
    )

    return LaunchDescription(args + [mapper])

# Known submission: a Python launch file (no demo.launch.xml) running exec 'mapper', with y_num 30.
