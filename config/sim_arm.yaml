# Parameters of sim_arm_node:
#   ros2 run assembly_assist sim_arm_node --ros-args --params-file config/sim_arm.yaml
sim_arm_node:
  ros__parameters:
    workcell: ''          # workcell YAML (the arm starts at its home); '' = the bundled config/workcell.yaml
    joint_states_topic: /joint_states
    trajectory_topic: /joint_trajectory_controller/joint_trajectory   # the arm
    gripper_topic: /gripper_controller/joint_trajectory               # the three fingers
    publish_rate: 100.0   # Hz
