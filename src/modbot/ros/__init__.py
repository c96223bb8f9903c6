"""modbot in the ROS 2 ecosystem, without a ROS installation.

* `recording`: telemetry to MCAP and rosbag2 files holding standard message types
  (``sensor_msgs/msg/JointState``, ``tf2_msgs/msg/TFMessage``...), so that Foxglove,
  PlotJuggler and ``ros2 bag`` open them without plugins;
* `bridge`: ``modbot ros``, a process speaking ROS 2's DDS conventions (CycloneDDS) for a
  running robot: ``/joint_states``, ``/robot_description``, a JointTrajectory command topic.

`mapping` is what both share: how a modbot robot's modules, pressures and tool map onto
ROS names and quantities. Heavy libraries are imported only by the module that needs them.
"""
