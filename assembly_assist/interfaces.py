"""The names and formats other tools rely on (../shared/INTERFACES.md), in one place.

Topic and service names (the defaults; every one is a node parameter of the same key), the QoS
of each topic in rosbag2's metadata vocabulary, and the one codec of the step text that the
prediction topics carry. Plain Python: the ROS shell turns the QoS entries into rclpy profiles
(``assembly_assist.ros.node_util.qos_profile``), and the method and the bags use them as data.
"""
from __future__ import annotations

NOOP = 'NOOP'
STEP_SEPARATOR = ','
STEPS_SEPARATOR = ';'  # between the steps of /assembly/predicted_steps

# The prediction methods of `assembly_assist evaluate` and `predict` (method/predictors.py).
METHODS = ('two-stage', 'event', 'one-stage', 'most-frequent', 'markov')

# Default names of infer_node's topics (each is a node parameter of the same key).
TOPICS = {
    'primary_action_topic': '/assembly/primary_action',
    'secondary_action_topic': '/assembly/secondary_action',
    'prediction_topic': '/assembly/predicted_secondary_action',
    'status_topic': '/assembly/prediction_status',
    'predicted_steps_topic': '/assembly/predicted_steps',
}
INPUT_KEYS = ('primary_action_topic', 'secondary_action_topic')
RESET_SERVICE = '/assembly/reset'

# Default names of the fetch planner's and the arm's topics.
FETCH_TOPICS = {
    'prediction_topic': TOPICS['prediction_topic'],
    'fetch_request_topic': '/assembly/fetch_request',
    'fetch_status_topic': '/assembly/fetch_status',
    'joint_states_topic': '/joint_states',
    'trajectory_topic': '/joint_trajectory_controller/joint_trajectory',
    'gripper_topic': '/gripper_controller/joint_trajectory',
    'fetch_cancel_topic': '/assembly/fetch_cancel',
    'robot_description_topic': '/robot_description',
    'markers_topic': '/assembly/workcell_markers',
}

# QoS of each topic as in INTERFACES.md, in rosbag2's metadata vocabulary.
ACTION_QOS = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
              'durability': 'volatile'}
LATCHED_QOS = {'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
               'durability': 'transient_local'}
SENSOR_QOS = {'history': 'keep_last', 'depth': 5, 'reliability': 'best_effort',
              'durability': 'volatile'}
QOS = {
    'primary_action_topic': ACTION_QOS,
    'secondary_action_topic': ACTION_QOS,
    'prediction_topic': LATCHED_QOS,
    'status_topic': ACTION_QOS,
    'fetch_request_topic': ACTION_QOS,
    'fetch_status_topic': ACTION_QOS,
    'joint_states_topic': SENSOR_QOS,
    'trajectory_topic': ACTION_QOS,
    'predicted_steps_topic': LATCHED_QOS,
    'gripper_topic': ACTION_QOS,
    'fetch_cancel_topic': ACTION_QOS,
    'robot_description_topic': LATCHED_QOS,
    'markers_topic': LATCHED_QOS,
}


def qos_of_topic(name: str) -> dict:
    """The QoS entry INTERFACES.md gives the topic called ``name`` by default, else ACTION_QOS."""
    for key, default in {**TOPICS, **FETCH_TOPICS}.items():
        if default == name:
            return QOS[key]
    return ACTION_QOS


class StepTextError(ValueError):
    """A step text that is not in the format of the prediction topics."""


def format_step(parts) -> str:
    """The text of a step set: its part types joined by ``,``, ``NOOP`` when empty."""
    return STEP_SEPARATOR.join(parts) if parts else NOOP


def parse_step(text: str) -> tuple[str, ...] | None:
    """The part types of a step text; ``()`` for ``NOOP``, None for ``''`` (an abstention).

    The inverse of ``format_step``: ASCII whitespace around the text and around each part is
    ignored; an empty part (``'a,,b'``) is a StepTextError.
    """
    text = text.strip()
    if not text:
        return None
    if text == NOOP:
        return ()
    parts = tuple(part.strip() for part in text.split(STEP_SEPARATOR))
    if not all(parts):
        raise StepTextError(f'step {text!r} has an empty part type')
    return parts


def parse_steps(text: str) -> list:
    """The steps of a predicted-steps text (``;``-separated): each as ``parse_step`` gives it.

    ``''`` is no step at all (the task is complete); ``'shelf;;NOOP'`` is three steps, the second
    an abstention (None).
    """
    if not text.strip():
        return []
    return [parse_step(step) for step in text.split(STEPS_SEPARATOR)]
