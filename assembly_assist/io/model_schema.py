"""The JSON Schema (Draft 2020-12) of the whole model file, kept here as a module constant.

``assembly_assist.io.model_file`` validates a model document against ``MODEL_SCHEMA`` (with
jsonschema) before it builds anything, then checks what a schema cannot say: that the lists of
each clustering agree in length and index range, and that every part, token and step names what
the model's task declares (``clustering_problem``, ``task_problem``). The layout is that of
``model_file.model_to_dict``.
"""
from __future__ import annotations

from assembly_assist.method.clustering import LINKAGES, ZERO_DISPERSION
from assembly_assist.method.model import LOW_LEVEL_CONTEXTS
from assembly_assist.method.steps import ABSTRACTIONS, EVENT_BASES

_NAME = {'type': 'string', 'minLength': 1, 'maxLength': 256}
_NAMES = {'type': 'array', 'items': _NAME}
_INDEX = {'type': 'integer', 'minimum': 0}
_INDICES = {'type': 'array', 'items': _INDEX}
_NUMBER = {'type': 'number'}

_CLUSTERING = {
    'threshold': _NUMBER,
    'score': {'type': ['number', 'null']},
    'cluster_sizes': _INDICES,
    'dominant': _INDICES,
    'person_cluster': _INDICES,
    # A sequence is a list of steps, a step a list of part types (or tokens, by abstraction).
    'sequences': {'type': 'array', 'minItems': 1,
                  'items': {'type': 'array', 'items': _NAMES}},
    'counts': {'type': 'array', 'items': {'type': 'integer', 'minimum': 1}},
    'leaf_cluster': _INDICES,
    'person_leaf': _INDICES,
    'candidates': {'type': 'array', 'items': {
        'type': 'array', 'minItems': 3, 'maxItems': 3,
        'prefixItems': [_NUMBER, _INDEX, {'anyOf': [_NUMBER, {'const': 'inf'}]}]}},
    'linkage': {'type': 'array', 'items': {'type': 'array', 'minItems': 4, 'maxItems': 4,
                                           'items': _NUMBER}},
}

MODEL_SCHEMA = {
    '$schema': 'https://json-schema.org/draft/2020-12/schema',
    'title': 'assembly_assist model file (format version 1)',
    'type': 'object',
    'required': ['format', 'format_version', 'task', 'options', 'demonstrations', 'high_level',
                 'low_level'],
    'additionalProperties': False,
    'properties': {
        'format': {'const': 'assembly_assist.model'},
        'format_version': {'const': 1},
        'task': {
            'type': 'object',
            'required': ['name', 'parts', 'primary_actions', 'secondary_actions'],
            'properties': {
                'name': _NAME,
                'parts': {**_NAMES, 'minItems': 1, 'uniqueItems': True},
                'primary_actions': {**_NAMES, 'minItems': 1, 'uniqueItems': True},
                'secondary_actions': {'type': 'object', 'additionalProperties': _NAME},
                'needs': {'type': 'object', 'additionalProperties': _NAMES},
                'display_names': {'type': 'object', 'additionalProperties': {'type': 'string'}},
            },
        },
        'options': {
            'type': 'object',
            'additionalProperties': False,
            'properties': {
                'abstraction': {'enum': list(ABSTRACTIONS)},
                'events_from': {'enum': list(EVENT_BASES)},
                'linkage': {'enum': list(LINKAGES)},
                'zero_dispersion': {'enum': list(ZERO_DISPERSION)},
                'low_level_context': {'enum': list(LOW_LEVEL_CONTEXTS)},
            },
        },
        'demonstrations': {'type': 'array', 'minItems': 1, 'items': {
            'type': 'object',
            'required': ['user', 'tokens'],
            'additionalProperties': False,
            'properties': {'user': {'type': ['string', 'integer']}, 'tokens': _NAMES,
                           'source': {'type': 'string'}},
        }},
        'high_level': {'type': 'object', 'required': list(_CLUSTERING),
                       'additionalProperties': False, 'properties': _CLUSTERING},
        'low_level': {'type': 'array', 'items': {
            'type': 'object',
            'required': ['event', 'people', *_CLUSTERING],
            'additionalProperties': False,
            'properties': {
                'event': {'type': 'object', 'required': ['parts', 'occurrence'],
                          'additionalProperties': False,
                          'properties': {'parts': _NAMES, 'occurrence': _INDEX}},
                'people': _INDICES,
                **_CLUSTERING,
            },
        }},
    },
}


def clustering_problem(data, people):
    """What is inconsistent in a clustering document of ``people`` people, or ''.

    The leaves' lists agree in length, every index is in range, the tree has one merge per leaf
    but one, and the redundant fields (written for readers) agree with what they summarize.
    """
    leaves = len(data['sequences'])
    if not len(data['counts']) == len(data['leaf_cluster']) == leaves:
        return f'{leaves} sequences but {len(data["counts"])} counts and ' \
               f'{len(data["leaf_cluster"])} leaf clusters'
    if len(data['person_leaf']) != people:
        return f'{len(data["person_leaf"])} person leaves for {people} people'
    if any(leaf >= leaves for leaf in data['person_leaf']):
        return 'a person leaf is out of range'
    if len(data['linkage']) != leaves - 1:
        return f'a tree of {len(data["linkage"])} merges for {leaves} sequences'
    sizes = [0] * (max(data['leaf_cluster']) + 1)
    for cluster, count in zip(data['leaf_cluster'], data['counts']):
        sizes[cluster] += count
    if sizes != data['cluster_sizes'] or sum(sizes) != people:
        return f'cluster sizes {data["cluster_sizes"]} do not match the leaves'
    if data['person_cluster'] != [data['leaf_cluster'][leaf] for leaf in data['person_leaf']]:
        return 'person clusters do not match the leaves'
    return ''


def task_problem(data, task):
    """What of a schema-valid model document names something ``task`` does not declare, or ''.

    ``data['options']['abstraction']`` says what the steps of the sequences hold: part types
    (``part``) or secondary tokens (``action``).
    """
    abstraction = data['options'].get('abstraction', 'part')
    vocabulary = set(task.parts) if abstraction == 'part' else set(task.secondary_actions)
    stages = [('high_level', data['high_level'])] + [
        (f'low_level[{i}]', entry) for i, entry in enumerate(data['low_level'])]
    people = len(data['demonstrations'])
    for where, stage in stages:
        for sequence in stage['sequences']:
            for step in sequence:
                undeclared = [name for name in step if name not in vocabulary]
                if undeclared:
                    return (f'{where}: sequence names {undeclared[0]!r}, not a '
                            f'{"part type" if abstraction == "part" else "secondary action"} '
                            f'of task {task.name!r}')
        if where != 'high_level':
            event = stage['event']['parts']
            if any(part not in task.parts for part in event):
                return f'{where}: event {event} names a part type task {task.name!r} lacks'
            if any(person >= people for person in stage['people']):
                return f'{where}: a person index is out of range ({people} demonstrations)'
        problem = clustering_problem(stage, people if where == 'high_level'
                                     else len(stage['people']))
        if problem:
            return f'{where}: {problem}'
    return ''
