"""The bridge's default ROS topic names, importable without DDS or the robot model.

`modbot --help` builds every subcommand's parser; the ``ros`` one shows these defaults, so
they live apart from `modbot.ros.bridge` (which loads cyclonedds' C library).
"""

DEFAULT_COMMAND_TOPIC = "/modbot/joint_trajectory"
DEFAULT_STATUS_TOPIC = "/modbot/trajectory_status"
