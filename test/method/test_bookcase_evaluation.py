"""The bookcase reconstruction, its generator, and leave-one-user-out evaluation."""
from collections import Counter
from pathlib import Path

from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.task_file import load_task
from assembly_assist.method.bookcase import DOMINANT_ORDERS, generate_users
from assembly_assist.method.demonstration import check_demonstration
from assembly_assist.method.evaluation import evaluate
from assembly_assist.method.model import person_of, train

ROOT = Path(__file__).resolve().parents[2]
BOOKCASE = load_task(ROOT / 'config/tasks/bookcase.yaml')
EVENT = {'C': ('connector',), 'F': ('long_board', 'short_board'), 'S': ('shelf',)}


def test_generated_people_do_every_connection_once_with_declared_parts():
    for demo in generate_users(200, seed=5):
        check_demonstration(demo, BOOKCASE)
        person = person_of(demo.tokens, BOOKCASE, 'part')
        assert sorted(person.primaries) == sorted(BOOKCASE.primary_actions)
        fetched = Counter(BOOKCASE.part_of(t) for t in demo.tokens if not BOOKCASE.is_primary(t))
        assert fetched == {'long_board': 2, 'short_board': 2, 'connector': 8, 'shelf': 5}


def test_generator_is_seeded_and_draws_the_dominant_event_orders():
    assert [d.tokens for d in generate_users(30, seed=3)] == \
           [d.tokens for d in generate_users(30, seed=3)]
    demos = generate_users(300, seed=4)
    orders = Counter(person_of(d.tokens, BOOKCASE, 'part').labels for d in demos)
    dominant = {tuple(EVENT[e] for e in order) for order in DOMINANT_ORDERS}
    share = sum(n for labels, n in orders.items() if labels in dominant) / len(demos)
    assert 0.75 < share < 0.95
    styles = Counter(d.meta['shelves'] for d in demos)
    assert set(styles) == {'both-sides', 'one-side-first'}


def test_bundled_users_are_the_generator_output():
    bundled = load_demonstrations([ROOT / 'data/bookcase/bookcase_users.csv'], BOOKCASE)
    assert [d.tokens for d in bundled] == [d.tokens for d in generate_users(18, seed=0)]


def test_two_stage_model_finds_the_dominant_orders():
    model = train(BOOKCASE, generate_users(60, seed=6))
    assert len(model.high.dominant()) >= 2
    assert (('shelf',), 0) in model.low


def test_leave_one_user_out_report(tmp_path):
    demos = generate_users(12, seed=8)
    methods = ['two-stage', 'event', 'most-frequent']
    report = evaluate(BOOKCASE, demos, methods, trials=3, progress=False)
    assert report['n_users'] == 12 and report['trials'] == 3
    for method in methods:
        result = report['methods'][method]
        assert len(result['per_user']) == 12 and len(result['per_timestep']) == 32
        assert 0 <= result['mean'] <= 1 and result['se'] >= 0
    assert set(report['tests']) == {'two-stage vs event', 'two-stage vs most-frequent',
                                    'event vs most-frequent'}
    assert report['methods']['two-stage']['mean'] > report['methods']['most-frequent']['mean']
