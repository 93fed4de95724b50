"""Constants and small helpers shared by the tests (fixtures are in conftest.py)."""
from pathlib import Path

from assembly_assist.interfaces import TOPICS
from assembly_assist.io.bags import SessionRecorder
from assembly_assist.method.demonstration import Demonstration
from assembly_assist.method.model import train
from assembly_assist.method.session import PRIMARY, OnlineSession
from assembly_assist.method.task import Task

ROOT = Path(__file__).resolve().parent.parent
TASK = ROOT / 'config/tasks/shelf_game.yaml'
DEMOS = ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'
HELD_OUT = '13433'

# A toy task: six connections, three part types, two preferences.
TOY = Task('toy', ('a', 'b', 'c'), ('p1', 'p2', 'p3', 'p4', 'p5', 'p6'),
           {'fa': 'a', 'fb': 'b', 'fc': 'c'})
X1 = 'fa p1 p2 fb p3 p4 fc p5 p6'          # events a, b, c
X3 = 'fa p1 p2 fb p3 fb p4 fc p5 p6'       # same events, fetches b twice
Y = 'fc p1 p2 fb p3 p4 fa p5 p6'           # events c, b, a


def toy_model(**options):
    """A model of the toy task trained on X1, X1, X3, Y, Y, Y."""
    demos = [Demonstration(f'u{i}', tuple(text.split()))
             for i, text in enumerate([X1, X1, X3, Y, Y, Y])]
    return train(TOY, demos, **options)




def predict_after(model, text, method='two-stage', seed=0):
    """The prediction of a session of the toy task after the tokens of ``text``."""
    session = OnlineSession(model, method, seed, assume_prediction_accepted=False, restart=False)
    for token in text.split():
        session.add(token)
    return session.prediction


def offline_texts(model, tokens, seed=0, horizon=None):
    """The prediction texts an OnlineSession gives: first, then after each primary action.

    With a horizon, the texts of the next ``horizon`` steps (``/assembly/predicted_steps``).
    """
    session = OnlineSession(model, seed=seed, horizon=horizon or 1)

    def text():
        return session.steps_text if horizon else session.text

    texts = [text()]
    for token in tokens:
        if session.add(token).kind == PRIMARY:
            texts.append(text())
    return texts


ROLE = {'p': 'primary_action_topic', 's': 'secondary_action_topic', 'x': 'prediction_topic'}


def record_session(directory, messages, close=True, **settings):
    """Record [(role letter, text)] as one session of SessionRecorder; the bag path."""
    recorder = SessionRecorder(directory, TOPICS, dict({'task': 'shelf_game'}, **settings))
    recorder.new_session(messages[0][1], 1000)
    for index, (role, text) in enumerate(messages[1:], start=1):
        recorder.record(ROLE[role], text, 1000 + index * 10**6)
    if close:
        recorder.close()
    return recorder.bags[0]
