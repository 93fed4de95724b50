"""The names and formats other tools rely on (../shared/INTERFACES.md), in one place.

Topic and service names (the defaults; every one is a node parameter of the same key), the QoS
of each topic in rosbag2's metadata vocabulary, and the one codec of the step text that the
prediction topics carry. Plain Python: the ROS shell turns the QoS entries into rclpy profiles
(``assembly_assist.ros.node_util.qos_profile``), and the method and the bags use them as data.
"""
from __future__ import annotations

import unicodedata

NOOP = 'NOOP'
STEP_SEPARATOR = ','
STEPS_SEPARATOR = ';'  # between the steps of /assembly/predicted_steps
HANDOVER = 'handover'  # the destination of a fetch to the person's hand (else a tray slot)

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


ASCII_WHITESPACE = ' \t\n\r\x0b\x0c'
# ASCII whitespace allowed around a token ('cl\r\n', an editor's indent); more is malformed.
MAX_PADDING = 8


class TextError(ValueError):
    """A text that is not a bare token: control characters, non-ASCII spaces, heavy padding."""


class StepTextError(TextError):
    """A step text that is not in the format of the prediction topics."""


def _unpadded(text: str) -> str:
    """``text`` without the ASCII whitespace around it; TextError if there is too much."""
    bare = text.strip(ASCII_WHITESPACE)
    if len(text) - len(bare) > MAX_PADDING:
        raise TextError(f'{len(text) - len(bare)} whitespace characters around {bare[:40]!r} '
                        f'(at most {MAX_PADDING})')
    return bare


def bare_token(text: str) -> str:
    r"""``text`` without the ASCII whitespace around it, if what is left can be a token.

    Raises TextError when more than ``MAX_PADDING`` ASCII whitespace characters surround it or
    when it holds any other whitespace (``\u00a0``, ``\u3000``, ``\x85``, an inner space)
    or a control or format character (NUL, ``\x1f``, zero-width spaces: Unicode category C).
    The empty string is returned as it is.
    """
    token = _unpadded(text)
    for char in token:
        if char.isspace() or unicodedata.category(char).startswith('C'):
            raise TextError(f'character {char!r} in {token[:40]!r} (only a bare token is read)')
    return token


def format_step(parts) -> str:
    """The text of a step set: its part types joined by ``,``, ``NOOP`` when empty."""
    return STEP_SEPARATOR.join(parts) if parts else NOOP


def parse_step(text: str) -> tuple[str, ...] | None:
    """The part types of a step text; ``()`` for ``NOOP``, None for ``''`` (an abstention).

    The inverse of ``format_step``: ASCII whitespace around the text and around each part is
    ignored (at most ``MAX_PADDING`` characters each); an empty part (``'a,,b'``) or a part
    that ``bare_token`` refuses is a StepTextError.
    """
    try:
        text = _unpadded(text)
        if not text:
            return None
        if text == NOOP:
            return ()
        parts = tuple(bare_token(part) for part in text.split(STEP_SEPARATOR))
    except TextError as error:
        raise StepTextError(f'step {text[:80]!r}: {error}') from None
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
