"""Child processes of the ROS tools: loopback DDS environment, start in a group, stop by SIGINT.

Plain Python (no rclpy), so that bringup, the demo, the benchmarks and the tests share it.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys


def local_ros_env(env=None, domain_id=None):
    """``env`` (default os.environ) with DDS kept on loopback and a domain id set if missing."""
    env = dict(os.environ if env is None else env)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_DOMAIN_ID', '42')
    return env


def keep_ros_local(domain_id=None):
    """Apply ``local_ros_env`` to this process (call before rclpy.init)."""
    os.environ.update(local_ros_env(domain_id=domain_id))


def module_command(module, args=()):
    """The command that runs ``module``'s main(), the way its console script would."""
    code = f'import sys; from {module} import main; sys.exit(main())'
    return [sys.executable, '-c', code, *args]


def start_process(cmd, env=None, **kwargs):
    """Start ``cmd`` in its own session (process group), so it can be stopped as a whole."""
    return subprocess.Popen(cmd, env=env, start_new_session=True, **kwargs)


def stop_process(proc, timeout=10.0, last=signal.SIGKILL):
    """SIGINT to ``proc``'s process group, then ``last`` after ``timeout`` s; its exit code.

    A ``last`` other than SIGKILL (SIGABRT: a process with faulthandler enabled prints every
    thread's traceback) gets 5 s before SIGKILL follows.
    """
    if proc.poll() is None:
        _signal_group(proc, signal.SIGINT)
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            _signal_group(proc, last)
        if last != signal.SIGKILL:
            try:
                return proc.wait(5.0)
            except subprocess.TimeoutExpired:
                _signal_group(proc, signal.SIGKILL)
    return proc.wait()


def _signal_group(proc, sig):
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass
