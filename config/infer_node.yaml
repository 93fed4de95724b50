# Parameters of infer_node:  ros2 run assembly_assist infer_node --ros-args --params-file config/infer_node.yaml
# (also accepted by assist_bringup --params-file). Values are the defaults; 'model' is left out so
# that the bundled share/assembly_assist/models/shelf_game.json is used unless you set it.
infer_node:
  ros__parameters:
    # model: /path/to/model.json         # written by 'assembly_assist train'
    task: ""                              # expected task of the model ('' = any)
    confidence_threshold: 0.0             # abstain (publish '') below this confidence
    assume_prediction_accepted: true      # no secondary action reported = the prediction was done
    record_dir: ""                        # one rosbag2 (MCAP) bag per session here ('' = off)
    seed: 0                               # random tie-breaks
    horizon: 3                            # steps predicted ahead on predicted_steps_topic
    reorder_window: 0.02                  # s an action is held to take both topics in send order (0 = on arrival)
    primary_action_topic: /assembly/primary_action
    secondary_action_topic: /assembly/secondary_action
    prediction_topic: /assembly/predicted_secondary_action
    predicted_steps_topic: /assembly/predicted_steps
    status_topic: /assembly/prediction_status
    reset_service: /assembly/reset
