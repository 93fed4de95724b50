"""The online session: every step and acceptance rule of INTERFACES.md (Step semantics)."""
import pytest

from assembly_assist.interfaces import MAX_PADDING
from assembly_assist.method.predictors import make_predictor
from assembly_assist.method.session import (
    MAX_CHARS,
    PRIMARY,
    SECONDARY,
    History,
    OnlineSession,
    SessionError,
    read_token,
)

from helpers import TOY, X1, predict_after, toy_model


def state(session):
    return (session.history.tokens, session.history.steps, session.time_step,
            session.prediction, session.number)


@pytest.fixture(scope='module')
def model():
    return toy_model()


@pytest.mark.parametrize('text, reason', [('', 'malformed'), ('   ', 'malformed'),
                                          ('x' * (MAX_CHARS + 1), 'malformed'),
                                          ('zz', 'undeclared'), ('p1\u00a0', 'malformed'),
                                          ('\u2003p1', 'malformed')])
def test_malformed_and_undeclared_inputs(text, reason):
    with pytest.raises(SessionError) as error:
        History(TOY).add(read_token(text))
    assert error.value.reason == reason


def test_ascii_whitespace_around_a_token_is_ignored():
    assert read_token(' \tp1\r\n') == 'p1'
    assert read_token(' ' * MAX_PADDING + 'p1') == 'p1'


# The strings of issue 8 that were once read as 'cl', and a few of their kind.
@pytest.mark.parametrize('text', ['cl\u00a0', '\u2003cl', 'cl\u3000', '\x85cl', '\x1fcl',
                                  ' ' * 254 + 'cl', 'cl\x00junk', 'cl\x00', '\x00cl', 'c\u200bl',
                                  'c l', 'cl\x7f', '\u2028cl', ' ' * (MAX_PADDING + 1) + 'cl',
                                  'cl' + '\n' * (MAX_PADDING + 1), ' ' * MAX_CHARS + 'cl'])
def test_only_a_bare_token_is_read(text):
    with pytest.raises(SessionError) as error:
        read_token(text)
    assert error.value.reason == 'malformed'


@pytest.mark.parametrize('token, kind', [('fa', PRIMARY), ('NOOP', PRIMARY), ('p1', SECONDARY)])
def test_a_token_on_the_wrong_topic_is_rejected(token, kind):
    history = History(TOY)
    with pytest.raises(SessionError) as error:
        history.add(token, kind)
    assert error.value.reason == 'wrong_topic' and history.tokens == ()


def test_the_step_set_is_what_was_reported_since_the_last_primary_action():
    history = History(TOY, assume_prediction_accepted=False)
    for token in 'fa fb p1 p2 fc NOOP p3'.split():
        history.add(token)
    assert history.steps == (('a', 'b'), (), ('c',))
    assert history.tokens == ('fa', 'fb', 'p1', 'p2', 'fc', 'NOOP', 'p3')


def test_with_nothing_reported_the_published_prediction_counts():
    history = History(TOY, assume_prediction_accepted=True)
    history.publish(('b',))
    history.add('p1')
    history.publish(None)                              # abstained: counts as NOOP
    history.add('p2')
    history.publish(('c',))
    history.add('NOOP')                                # reported: nothing was fetched
    history.add('p3')
    history.publish(('a',))
    history.add('fb')                                  # reported: what was done, not the guess
    history.add('p4')
    assert history.steps == (('b',), (), (), ('b',))
    assert history.tokens == ('b', 'p1', 'p2', 'NOOP', 'p3', 'fb', 'p4')


def test_without_the_assumption_the_prediction_does_not_count():
    history = History(TOY, assume_prediction_accepted=False)
    history.publish(('b',))
    history.add('p1')
    assert history.steps == ((),)


def test_a_prediction_of_undeclared_parts_is_refused():
    with pytest.raises(SessionError, match='not declared'):
        History(TOY).publish(('unicorn',))


def test_a_primary_action_already_performed_is_repeated_and_changes_nothing(model):
    session = OnlineSession(model, assume_prediction_accepted=False)
    session.add('fa')
    session.add('p1')
    session.add('fb')
    before = state(session)
    for text in ('p1', ' p1 '):
        with pytest.raises(SessionError) as error:
            session.add(text, PRIMARY)
        assert error.value.reason == 'repeated'
    assert state(session) == before
    assert session.rejected['repeated'] == 2
    session.add('p2')
    assert session.history.steps == (('a',), ('b',))


def test_every_rejection_is_counted_and_changes_nothing(model):
    session = OnlineSession(model, assume_prediction_accepted=False)
    session.add('fa')
    session.add('p1')
    before = state(session)
    for text, kind in [('', None), ('zz', PRIMARY), ('fa', PRIMARY), ('p2', SECONDARY),
                       ('p1', PRIMARY), ('x' * 300, SECONDARY)]:
        with pytest.raises(SessionError):
            session.add(text, kind)
    assert state(session) == before
    assert dict(session.rejected) == {'malformed': 2, 'undeclared': 1, 'wrong_topic': 2,
                                      'repeated': 1}


def test_completing_the_task_starts_the_next_person(model):
    session = OnlineSession(model, assume_prediction_accepted=False)
    accepted = [session.add(token) for token in X1.split()]
    assert [a.completed for a in accepted] == [False] * 8 + [True]
    assert session.number == 2 and session.time_step == 0
    assert session.prediction.step is not None
    with pytest.raises(SessionError) as error:        # ros2 topic pub repeating the last one
        session.add('p6')
    assert error.value.reason == 'repeated'
    session.add('p1')                                  # the next person may start with p1
    assert session.history.primaries == ('p1',)


def test_reset_starts_the_next_person_and_forgets_the_last_action(model):
    session = OnlineSession(model, assume_prediction_accepted=False)
    session.add('p1')
    session.reset()
    assert session.number == 2 and session.history.tokens == ()
    session.add('p1')
    assert session.history.primaries == ('p1',)


def test_without_restart_a_complete_session_predicts_nothing(model):
    session = OnlineSession(model, assume_prediction_accepted=False, restart=False)
    for token in X1.split():
        session.add(token)
    assert session.complete and session.prediction.step is None and session.text == ''
    with pytest.raises(SessionError, match='complete'):
        session.add('fa')


def test_the_session_uses_the_published_prediction(model):
    session = OnlineSession(model, seed=0)
    first = session.prediction.step
    session.add('p1')
    assert session.history.steps[0] == first
    session.add('NOOP')
    session.add('p2')
    assert session.history.steps[1] == ()


def test_an_abstention_counts_as_noop_and_the_threshold_is_live(model):
    session = OnlineSession(model, seed=0, confidence_threshold=1.01)
    assert session.text == '' and session.history.published is None
    session.add('p1')
    assert session.history.steps == ((),)
    session.set_confidence_threshold(0.0)
    assert session.text != '' and session.history.published == session.prediction.step


def test_assume_prediction_accepted_can_change_between_actions(model):
    session = OnlineSession(model, seed=0)
    session.set_assume_prediction_accepted(False)
    session.add('p1')
    assert session.history.steps == ((),)


def test_abstention_below_the_confidence_threshold():
    prediction = predict_after(toy_model(), 'fa p1 p2 fb p3')
    assert 0 < prediction.confidence <= 1
    assert prediction.text(prediction.confidence + 1e-9) == ''
    assert prediction.text(prediction.confidence) == 'NOOP'


def test_sessions_may_share_a_predictor_of_their_model_and_method(model):
    shared = make_predictor(model)
    a = OnlineSession(model, seed=3, predictor=shared)
    b = OnlineSession(model, seed=3)
    for token in 'fa p1 p2'.split():
        a.add(token)
        b.add(token)
    assert a.prediction == b.prediction
    with pytest.raises(ValueError, match='another model or method'):
        OnlineSession(model, 'markov', predictor=shared)
    with pytest.raises(ValueError, match='another model or method'):
        OnlineSession(toy_model(), predictor=shared)


def test_the_horizon_adds_steps_without_changing_the_predictions():
    model = toy_model()
    one, three = OnlineSession(model, seed=3), OnlineSession(model, seed=3, horizon=3)
    tokens = X1.split()
    for token in tokens:
        for session in (one, three):
            session.add(token)
        assert three.prediction.step == one.prediction.step
        assert three.steps[0].step == three.prediction.step and len(three.steps) <= 3
        assert three.steps_text.split(';')[0] == three.text
    assert one.steps_text == one.text
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match='horizon must be a positive int'):
            OnlineSession(model, horizon=bad)
