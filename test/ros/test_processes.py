"""stop_process: SIGINT to the group, then the last signal; a hung process says where it hangs."""

import signal
import subprocess
import sys

from assembly_assist.ros.processes import start_process, stop_process

SLEEPER = """
import time
print('ready', flush=True)
def wait_here():
    time.sleep(60)
wait_here()
"""
STUBBORN = 'import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n' + SLEEPER


def started(code, env=None):
    proc = start_process(
        [sys.executable, '-c', code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline() == 'ready\n'
    return proc


def test_a_process_that_stops_on_sigint_gives_its_exit_code():
    proc = started(SLEEPER)
    assert stop_process(proc, timeout=10.0) == -signal.SIGINT  # Python dies by the signal
    assert 'KeyboardInterrupt' in proc.stderr.read()


def test_a_process_that_ignores_sigint_is_killed_after_the_timeout():
    proc = started(STUBBORN)
    assert stop_process(proc, timeout=0.5) == -signal.SIGKILL


def test_sigabrt_as_the_last_signal_prints_where_a_hung_process_waits():
    proc = started(STUBBORN, env={'PYTHONFAULTHANDLER': '1'})
    assert stop_process(proc, timeout=0.5, last=signal.SIGABRT) == -signal.SIGABRT
    dump = proc.stderr.read()
    assert 'Fatal Python error: Aborted' in dump
    assert 'wait_here' in dump
