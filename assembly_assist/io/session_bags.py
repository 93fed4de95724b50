"""Demonstrations from rosbag2 session bags."""
from __future__ import annotations

from assembly_assist.interfaces import NOOP, TOPICS
from assembly_assist.io.bags import (
    CUSTOM,
    ROLES,
    STRING,
    BagError,
    bag_custom_data,
    bag_messages,
    decode_string,
    find_bags,
)
from assembly_assist.method.demonstration import Demonstration


def read_session_bags(path, task, assume_prediction_accepted=None):
    """The demonstrations of the bags at ``path`` (see the module docstring for the rules).

    ``assume_prediction_accepted`` overrides what each bag recorded (None: as recorded, true
    for bags that do not say).
    """
    demos = []
    for bag in find_bags(path):
        custom = bag_custom_data(bag) if bag.is_dir() else {}
        recorded_task = custom.get(CUSTOM + 'task')
        if recorded_task not in (None, task.name):
            raise BagError(f'{bag}: recorded for task {recorded_task!r}, not {task.name!r}')
        assume = assume_prediction_accepted
        if assume is None:
            assume = custom.get(CUSTOM + 'assume_prediction_accepted', 'true') == 'true'
        roles = {custom.get(CUSTOM + role, TOPICS[role]): role for role in ROLES}
        texts = []
        for topic, msgtype, _, data in bag_messages(bag, set(roles)):
            if msgtype != STRING:
                raise BagError(f'{bag}: topic {topic} has type {msgtype}, expected {STRING}')
            texts.append((roles[topic], decode_string(data).strip()))
        sessions = split_sessions(texts, task, assume)
        for number, tokens in enumerate(sessions, start=1):
            user = bag.stem if len(sessions) == 1 else f'{bag.stem}-{number}'
            complete = sum(task.is_primary(t) for t in tokens) == len(task.primary_actions)
            demos.append(Demonstration(user, tokens, {'bag': str(bag), 'session': number,
                                                      'complete': complete},
                                       f'{bag} (session {number})'))
    if not demos:
        raise BagError(f'{path}: no session with a primary action')
    return demos


def split_sessions(messages, task, assume_prediction_accepted=True):
    """Token sequences of the sessions in ``messages``, [(role, text)] in recorded order."""
    sessions, tokens, done, step, last, prediction = [], [], [], [], None, None

    def close():
        if done:
            sessions.append(tuple(tokens))
        tokens.clear()
        done.clear()

    for role, text in messages:
        if role == 'prediction_topic':
            prediction = text
        elif role == 'secondary_action_topic':
            if text == NOOP or task.is_secondary(text):
                step.append(text)
        elif task.is_primary(text) and text != last:
            if text in done:
                close()
            if not step and assume_prediction_accepted and prediction is not None:
                step = _prediction_tokens(prediction, task)
            tokens.extend(step + [text])
            done.append(text)
            step, last = [], text
            if len(done) == len(task.primary_actions):
                close()
    close()
    return sessions


def _prediction_tokens(text, task):
    if text in ('', NOOP):
        return []
    parts = text.split(',')
    undeclared = [p for p in parts if p not in task.parts]
    if undeclared:
        raise BagError(f'prediction {text!r} names parts not declared by task {task.name}: '
                       f'{undeclared}')
    return parts
