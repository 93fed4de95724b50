"""The step-text codec and the QoS table of INTERFACES.md."""
import pytest

from assembly_assist.interfaces import (
    ACTION_QOS,
    FETCH_TOPICS,
    LATCHED_QOS,
    MAX_PADDING,
    NOOP,
    QOS,
    TOPICS,
    StepTextError,
    TextError,
    bare_token,
    format_step,
    parse_step,
    parse_steps,
    qos_of_topic,
)


@pytest.mark.parametrize('parts, text', [(('shelf',), 'shelf'),
                                         (('long_column', 'short_column'),
                                          'long_column,short_column'),
                                         ((), NOOP)])
def test_format_and_parse_are_inverse(parts, text):
    assert format_step(parts) == text
    assert parse_step(text) == parts


def test_parse_step_ignores_spaces_and_abstains_on_empty_text():
    assert parse_step(' long_column, short_column ') == ('long_column', 'short_column')
    assert parse_step('') is None and parse_step('  ') is None


def test_parse_step_rejects_an_empty_part():
    with pytest.raises(StepTextError, match='empty part'):
        parse_step('shelf,,long_column')


@pytest.mark.parametrize('text', ['shelf\u00a0', '\u2003shelf', 'shelf,\u3000long_column',
                                  '\x85shelf', '\x1fshelf', 'shelf\x00junk', 'shelf, long column',
                                  ' ' * 254 + 'shelf', 'shelf,' + ' ' * 20 + 'long_column'])
def test_parse_step_reads_only_bare_part_types(text):
    with pytest.raises(StepTextError):
        parse_step(text)


def test_bare_token_allows_a_little_ascii_whitespace():
    assert bare_token(' \tshelf\r\n') == 'shelf'
    assert bare_token(' ' * MAX_PADDING) == ''
    with pytest.raises(TextError, match='at most'):
        bare_token(' ' * (MAX_PADDING + 1) + 'shelf')


def test_every_default_topic_has_its_qos():
    assert set(TOPICS) | set(FETCH_TOPICS) <= set(QOS)
    assert qos_of_topic(TOPICS['prediction_topic']) is LATCHED_QOS
    assert qos_of_topic(TOPICS['primary_action_topic']) is ACTION_QOS
    assert qos_of_topic('/some/other_topic') is ACTION_QOS
    assert qos_of_topic(FETCH_TOPICS['joint_states_topic'])['reliability'] == 'best_effort'


def test_predicted_steps_text_round_trip():
    assert parse_steps('') == [] and parse_steps('  ') == []
    assert parse_steps('shelf;;NOOP;long_column,short_column') == [
        ('shelf',), None, (), ('long_column', 'short_column')]
    with pytest.raises(StepTextError):
        parse_steps('shelf;a,,b')
