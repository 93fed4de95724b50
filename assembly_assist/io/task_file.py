"""Task definition files (INTERFACES.md, Task definition): YAML, checked on load."""
from __future__ import annotations

from assembly_assist.io.resources import read_yaml
from assembly_assist.method.task import TaskError, task_from_dict


def load_task(path):
    """Load and validate a task definition YAML file."""
    return task_from_dict(read_yaml(path, TaskError, 'task file'), str(path))
