"""Demonstrations from rosbag2 session bags, rebuilt by the online session's own rules.

The recorded messages of the action and prediction topics are replayed, in recorded order,
through ``assembly_assist.method.session.History``: the step semantics are those of infer_node
(as the bag recorded them in its custom_data, ``assume_prediction_accepted``; true for a bag
that does not say), and inputs the node rejects are skipped the same way. One reading rule is
the bag's own: a primary action the current person already performed (other than a repeat of the
last one, ``ros2 topic pub`` at 1 Hz) starts a new person, as after ``/assembly/reset`` in a bag
of ``ros2 bag record``. Each person with a primary action is one demonstration.
"""
from __future__ import annotations

from assembly_assist.interfaces import TOPICS, StepTextError, parse_step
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
from assembly_assist.method.session import PRIMARY, SECONDARY, History, SessionError, read_token

KINDS = {'primary_action_topic': PRIMARY, 'secondary_action_topic': SECONDARY}


def read_session_bags(path, task, assume_prediction_accepted=None):
    """The demonstrations of the bags at ``path`` (a bag, an MCAP or sqlite3 file, a folder).

    ``assume_prediction_accepted`` overrides what each bag recorded (None: as recorded).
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
            texts.append((roles[topic], decode_string(data)))
        try:
            sessions = split_sessions(texts, task, assume)
        except BagError as error:
            raise BagError(f'{bag}: {error}') from None
        for number, tokens in enumerate(sessions, start=1):
            complete = sum(task.is_primary(t) for t in tokens) == len(task.primary_actions)
            user = bag.stem if len(sessions) == 1 else f'{bag.stem}-{number}'
            demos.append(Demonstration(user, tokens, {'bag': str(bag), 'session': number,
                                                      'complete': complete},
                                       f'{bag} (session {number})'))
    if not demos:
        raise BagError(f'{path}: no session with a primary action')
    return demos


def split_sessions(messages, task, assume_prediction_accepted=True):
    """The people in ``messages``, [(role, text)] in recorded order, replayed through History.

    Returns the token sequence of every person with a primary action.
    """
    replay = _Replay(task, assume_prediction_accepted)
    for role, text in messages:
        if role == 'prediction_topic':
            replay.prediction(text)
        else:
            replay.action(text, KINDS[role])
    replay.next_person()
    return replay.sessions


class _Replay:
    """The people of a recording, one History each."""

    def __init__(self, task, assume_prediction_accepted):
        self.task = task
        self.assume = assume_prediction_accepted
        self.sessions = []
        self.history = History(task, 'part', assume_prediction_accepted)

    def prediction(self, text):
        try:
            self.history.publish(parse_step(text))
        except (StepTextError, SessionError) as error:
            raise BagError(f'prediction {text!r}: {error}') from None

    def action(self, text, kind):
        try:
            token = read_token(text)
            if token == self.history.last_primary:
                return                      # ros2 topic pub at 1 Hz
            accepted = self._add(token, kind)
        except SessionError:
            return                          # rejected by the node too: not part of the session
        if accepted.completed:
            self.next_person()

    def _add(self, token, kind):
        try:
            return self.history.add(token, kind)
        except SessionError as error:
            if error.reason != 'repeated' or token not in self.history.primaries:
                raise
        self.next_person()
        return self.history.add(token, kind)

    def next_person(self):
        """Close the current person (if they did anything); the published prediction carries."""
        if self.history.primaries:
            self.sessions.append(self.history.tokens)
        published = self.history.published
        self.history = History(self.task, 'part', self.assume, self.history.last_primary)
        self.history.publish(published)
