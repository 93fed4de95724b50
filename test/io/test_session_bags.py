"""Demonstrations from session bags: the recorded step semantics, rejected inputs, sessions."""
from assembly_assist.io.session_bags import read_session_bags, split_sessions

from helpers import record_session as record


def test_assumed_steps_follow_the_recorded_choice(tmp_path, task):
    messages = [('x', 'long_column'), ('p', 'cl'), ('x', 'short_column,shelf'), ('s', 'sf1'),
                ('p', 'cr'), ('x', ''), ('p', 's1l'), ('x', 'NOOP'), ('p', 's1r')]
    [assumed] = read_session_bags(record(tmp_path / 'a', messages), task)
    assert assumed.tokens == ('long_column', 'cl', 'sf1', 'cr', 's1l', 's1r')
    [literal] = read_session_bags(
        record(tmp_path / 'b', messages, assume_prediction_accepted='false'), task)
    assert literal.tokens == ('cl', 'sf1', 'cr', 's1l', 's1r')


def test_inputs_the_node_rejects_are_skipped_and_sessions_split():
    from assembly_assist.io.task_file import load_task

    from helpers import TASK
    task = load_task(TASK)
    messages = [('prediction_topic', 'NOOP'),
                ('secondary_action_topic', 'lr_left'), ('primary_action_topic', 'cl'),
                ('primary_action_topic', 'cl'),             # ros2 topic pub at 1 Hz
                ('primary_action_topic', 'bogus'), ('secondary_action_topic', 'cl'),
                ('secondary_action_topic', 'x' * 300), ('secondary_action_topic', 'sm_left'),
                ('primary_action_topic', 'cr'),
                ('primary_action_topic', 'cl'),             # performed before: a new person
                ('primary_action_topic', 's1l')]
    assert split_sessions(messages, task) == [('lr_left', 'cl', 'sm_left', 'cr'),
                                              ('cl', 's1l')]
    complete = [('primary_action_topic', t) for t in task.primary_actions]
    again = complete + [('primary_action_topic', task.primary_actions[-1])] + complete
    assert len(split_sessions(again, task)) == 2
