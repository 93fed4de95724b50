# Parameters of fetch_planner_node:
#   ros2 run assembly_assist fetch_planner_node --ros-args --params-file config/fetch_planner.yaml
fetch_planner_node:
  ros__parameters:
    workcell: ''          # workcell YAML; '' = the bundled config/workcell.yaml
    urdf: ''              # arm URDF; '' = the bundled models/j2n6s300.urdf
    task: ''              # task whose storage serves the fetches; '' = the workcell's default_task
    task_file: ''         # task YAML naming the secondary actions; '' = config/tasks/<task>.yaml
    predicted_steps_topic: /assembly/predicted_steps   # the next H steps, staged on the tray
    primary_action_topic: /assembly/primary_action     # a step of the person ends
    secondary_action_topic: /assembly/secondary_action # the person took a part
    fetch_request_topic: /assembly/fetch_request       # bring this part type to the handover
    fetch_cancel_topic: /assembly/fetch_cancel         # drop waiting requests ('' = all)
    fetch_status_topic: /assembly/fetch_status
    joint_states_topic: /joint_states
    trajectory_topic: /joint_trajectory_controller/joint_trajectory
    gripper_topic: /gripper_controller/joint_trajectory
    robot_description_topic: /robot_description
    markers_topic: /assembly/workcell_markers
    arrival_tolerance: 0.01   # rad: joint states this close to the final point count as arrived
    arrival_timeout: 5.0      # s after a trajectory's end before an unfinished fetch fails
    max_requests: 10          # requests waiting at most; one more is refused (status failed)
    stage_predictions: true   # stage predicted parts on the tray (false: requests only)
    home_after: 5.0           # s with nothing to fetch before the arm goes home
