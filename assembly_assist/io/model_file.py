"""The model file (INTERFACES.md, Model): human-readable JSON, never pickle, with a format version.

It holds the task, the options, the training demonstrations and both stages' clusters with their
thresholds and scores. Loading checks, before anything is built, the format and its version, the
whole document against the JSON Schema ``model_schema.MODEL_SCHEMA`` (jsonschema, Draft 2020-12),
then every part, token and index against the model's task (``model_schema.task_problem``); any
failure, a file nested too deep for the JSON parser included, is one ModelError.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from assembly_assist.io.model_schema import MODEL_SCHEMA, task_problem
from assembly_assist.method.clustering import Clustering
from assembly_assist.method.demonstration import Demonstration, check_demonstration
from assembly_assist.method.model import Model, check_options, people_of
from assembly_assist.method.task import task_from_dict

FORMAT = 'assembly_assist.model'
FORMAT_VERSION = 1
_VALIDATOR = Draft202012Validator(MODEL_SCHEMA)


class ModelError(ValueError):
    """A model file is missing, malformed, of another format version or of another task."""


def save_model(model, path):
    """Write ``model`` to ``path`` as human-readable JSON."""
    Path(path).write_text(json.dumps(model_to_dict(model), indent=1) + '\n')


def _clustering_to_dict(clustering):
    return {'threshold': clustering.threshold,
            'score': None if np.isnan(clustering.score) else clustering.score,
            'cluster_sizes': clustering.cluster_sizes().tolist(),
            'dominant': clustering.dominant(),
            'person_cluster': clustering.person_cluster.tolist(),
            'sequences': [list(map(list, s)) for s in clustering.sequences],
            'counts': clustering.counts.tolist(),
            'leaf_cluster': clustering.leaf_cluster.tolist(),
            'person_leaf': clustering.person_leaf.tolist(),
            'candidates': [[t, k, s if np.isfinite(s) else 'inf']
                           for t, k, s in clustering.candidates],
            'linkage': np.asarray(clustering.tree).tolist()}


def _clustering_from_dict(data):
    score = data['score']
    return Clustering(
        sequences=[tuple(tuple(x) for x in s) for s in data['sequences']],
        counts=np.array(data['counts'], dtype=int),
        leaf_cluster=np.array(data['leaf_cluster'], dtype=int),
        person_leaf=np.array(data['person_leaf'], dtype=int),
        threshold=float(data['threshold']),
        score=float('nan') if score is None else float(score),
        tree=np.array(data['linkage'], dtype=float).reshape(-1, 4),
        candidates=[(t, k, float(s)) for t, k, s in data['candidates']])


def model_to_dict(model):
    """The JSON document of a model."""
    return {
        'format': FORMAT,
        'format_version': FORMAT_VERSION,
        'task': model.task.to_dict(),
        'options': model.options,
        'demonstrations': [{'user': d.user, 'tokens': list(d.tokens), 'source': d.source}
                           for d in model.demos],
        'high_level': _clustering_to_dict(model.high),
        'low_level': [{'event': {'parts': list(key[0]), 'occurrence': key[1]},
                       'people': indices, **_clustering_to_dict(clusters)}
                      for key, (indices, clusters) in model.low.items()],
    }


def model_from_dict(data, source='<model>'):
    """Rebuild a Model from its JSON document; ModelError names ``source`` on any problem."""
    if not isinstance(data, dict) or data.get('format') != FORMAT:
        raise ModelError(f'{source}: not an assembly_assist model file')
    if data.get('format_version') != FORMAT_VERSION:
        raise ModelError(f'{source}: model format version {data.get("format_version")!r}, '
                         f'this assembly_assist reads version {FORMAT_VERSION}; retrain it')
    error = best_match(_VALIDATOR.iter_errors(data))
    if error is not None:
        raise ModelError(f'{source}: malformed model at {error.json_path}: '
                         f'{_shown(error.message)}')
    try:
        task = task_from_dict(data['task'], f'{source} (task)')
        options = check_options(data['options'])
        demos = [check_demonstration(Demonstration(str(d['user']), tuple(d['tokens']), {},
                                                   d.get('source', '')), task)
                 for d in data['demonstrations']]
    except ValueError as error:                   # TaskError, DemoError, a bad option
        raise ModelError(f'{source}: {error}') from None
    problem = task_problem(data, task)
    if problem:
        raise ModelError(f'{source}: {problem}')
    people = people_of(demos, task, options)
    high = _clustering_from_dict(data['high_level'])
    low = {(tuple(entry['event']['parts']), entry['event']['occurrence']):
           (list(entry['people']), _clustering_from_dict(entry)) for entry in data['low_level']}
    return Model(task, options, demos, people, high, low)


def _shown(text, limit=200):
    """``text`` cut to ``limit`` characters (a schema error may quote a whole subtree)."""
    return text if len(text) <= limit else f'{text[:limit]}...'


def load_model(path, task_name=None, task=None):
    """Load a model file; ModelError if it is unreadable or of another task.

    ``task_name`` checks the task's name; ``task`` checks the whole vocabulary.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise ModelError(f'{path}: cannot read model ({error.strerror})') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ModelError(f'{path}: not a JSON model file ({error})') from None
    except RecursionError:
        raise ModelError(f'{path}: not a JSON model file (nested too deep)') from None
    model = model_from_dict(data, str(path))
    wanted = task.name if task is not None else task_name
    if wanted is not None and model.task.name != wanted:
        raise ModelError(f'{path}: model of task {model.task.name!r}, expected {wanted!r}')
    if task is not None and model.task.to_dict() != task.to_dict():
        raise ModelError(f'{path}: model of another version of task {task.name!r} '
                         '(its vocabulary differs); retrain it')
    return model
