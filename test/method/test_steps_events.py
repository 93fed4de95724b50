"""Step sets and events (Sec. III-A, Algorithm 1)."""
from collections import Counter
from pathlib import Path

import pytest

from assembly_assist.interfaces import format_step as step_text
from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.task_file import load_task
from assembly_assist.method.steps import event_keys, event_labels, events, split_steps
from assembly_assist.method.task import TaskError

ROOT = Path(__file__).resolve().parents[2]
SHELF_TASK = load_task(ROOT / 'config/tasks/shelf_game.yaml')
SHELF_DATA = ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'

L, S, F = ('long_column',), ('short_column',), ('shelf',)
LS = ('long_column', 'short_column')


def test_step_sets_are_the_secondary_actions_before_each_primary_action():
    tokens = ['lr_left', 'sm_left', 'cl', 'lr_right', 'cr', 'sf1', 's1l', 's1r']
    sequence = split_steps(tokens, SHELF_TASK)
    assert sequence.primaries == ('cl', 'cr', 's1l', 's1r')
    assert sequence.steps == (LS, L, F, ())
    raw = split_steps(tokens, SHELF_TASK, 'action')
    assert raw.steps == (('lr_left', 'sm_left'), ('lr_right',), ('sf1',), ())
    assert step_text(sequence.steps[0]) == 'long_column,short_column'
    assert step_text(()) == 'NOOP'


def test_explicit_noop_token_is_an_empty_step():
    assert split_steps(['NOOP', 'cl', 'sf1', 's1l'], SHELF_TASK).steps == ((), F)


def test_undeclared_secondary_token_is_rejected():
    with pytest.raises(TaskError, match='bogus'):
        split_steps(['bogus', 'cl'], SHELF_TASK)


def test_worked_example_columns_then_shelves():
    """A person fetches both columns' parts, connects them, then fetches and screws each shelf.

    Steps by part type: {long, short}, {long, short}, then {shelf}, NOOP per shelf. The
    columns form one event; every shelf step needs only shelves, and the NOOP steps need nothing,
    so all shelves are one event: two events, the last one emitted as well.
    """
    tokens = ('lr_left sm_left cl lr_right sm_right cr sf1 s1l s1r sf2 s2l s2r '
              'sf3 s3l s3r sf4 s4l s4r sf5 s5l s5r').split()
    found = events(split_steps(tokens, SHELF_TASK).part_steps)
    assert [(e.label, e.start, e.stop) for e in found] == [(LS, 0, 2), (F, 2, 12)]


def test_subset_continues_an_event_and_a_new_part_starts_one():
    # {long, short} then {long}: still the columns event; {shelf} opens a new one; then {short}
    # is not a subset of {shelf}: a third event; NOOP continues whatever runs.
    steps = [LS, L, F, (), S, (), L]
    found = events(steps)
    assert [(e.label, e.start, e.stop) for e in found] == [
        (LS, 0, 2), (F, 2, 4), (S, 4, 6), (L, 6, 7)]


def test_leading_noop_joins_the_first_event_and_empty_input_has_no_event():
    assert [(e.label, e.start, e.stop) for e in events([(), (), F, ()])] == [(F, 0, 4)]
    assert events([]) == []
    assert [(e.label, e.start, e.stop) for e in events([(), ()])] == [((), 0, 2)]


def test_event_keys_number_repeated_events():
    assert event_keys([LS, F, L, F]) == ((LS, 0), (F, 0), (L, 0), (F, 1))


def test_events_of_a_prefix_are_a_prefix_of_the_events():
    # Algorithm 1 is online: inference recomputes events of the history after each action.
    steps = [LS, L, F, (), S, (), L, F]
    full = event_labels(steps)
    for t in range(len(steps) + 1):
        prefix = event_labels(steps[:t])
        assert full[:len(prefix)] == prefix


def test_shelf_game_event_sequences_match_the_published_facts():
    """133 of the 161 rounds are columns-then-shelves (data/shelf_game/PROVENANCE.md)."""
    demos = load_demonstrations([SHELF_DATA], SHELF_TASK, rounds='all')
    assert len(demos) == 161
    counts = Counter(event_labels(split_steps(d.tokens, SHELF_TASK).part_steps) for d in demos)
    assert counts[(LS, F)] == 133
    assert len(counts) == 9


def test_events_from_needs_follow_the_declared_parts_of_each_connection():
    """Cut by what each connection needs, the 161 rounds have the data note's 11 distinct event
    sequences (counting each event's length): 133 columns-then-shelves."""
    from assembly_assist.method.model import person_of
    demos = load_demonstrations([SHELF_DATA], SHELF_TASK, rounds='all')
    people = [person_of(d.tokens, SHELF_TASK, 'part', 'needs') for d in demos]
    with_lengths = Counter(tuple((e.label, e.stop - e.start) for e in p.events) for p in people)
    assert len(with_lengths) == 11
    assert with_lengths[((LS, 2), (F, 10))] == 133
    # A fetch made early does not move the event boundary: only the connections count.
    early = person_of('lr_left sm_left sf1 cl lr_right sm_right cr s1l s1r'.split(), SHELF_TASK,
                      'part', 'needs')
    assert [(e.label, e.start, e.stop) for e in early.events] == [(LS, 0, 2), (F, 2, 4)]


def test_events_from_needs_requires_the_task_to_declare_them():
    from assembly_assist.method.steps import event_basis
    from assembly_assist.method.task import Task
    bare = Task('t', ('a',), ('p',), {'fa': 'a'})
    with pytest.raises(ValueError, match='declares no "needs"'):
        event_basis([('a',)], ['p'], bare, 'needs')
    with pytest.raises(TaskError, match="undeclared parts \\['z'\\]"):
        Task('t', ('a',), ('p',), {'fa': 'a'}, needs={'p': ('z',)})
    with pytest.raises(TaskError, match="undeclared primary action 'q'"):
        Task('t', ('a',), ('p',), {'fa': 'a'}, needs={'q': ('a',)})
