"""The member threads of the kernels in a process made by fork (found by mutation testing:
mutmut forks a worker per mutant from a process whose kernels already ran on threads)."""
import os
import signal
import time

import pytest

from mjdob.kernels import base

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")


def sys_flush():
    import sys
    sys.stdout.flush()
    sys.stderr.flush()


def _count(lo, hi, out):
    time.sleep(0.05)  # long enough that the pool starts both its threads
    for b in range(lo, hi):
        out[b] += 1


def test_a_forked_child_runs_member_threads_of_its_own(monkeypatch):
    monkeypatch.setattr(base, "threads", lambda: 2)
    monkeypatch.setattr(base, "_POOL", None)
    out = [0] * 32
    base.parallel_members(_count, 32, out)  # the parent's pool now exists, with 2 threads
    assert out == [1] * 32 and len(base._POOL._threads) == 2
    time.sleep(0.2)  # the parent's threads go idle (as between two mutmut workers)
    sys_flush()
    pid = os.fork()
    if pid == 0:  # the child: the same call must finish on threads of its own
        try:
            mine = [0] * 32
            base.parallel_members(_count, 32, mine)
            os._exit(0 if mine == [1] * 32 else 1)
        except BaseException:
            os._exit(2)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            assert os.waitstatus_to_exitcode(status) == 0
            return
        time.sleep(0.05)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    pytest.fail("the forked child hung on the pool it inherited (its threads are not copied)")


def test_the_parent_keeps_its_pool_after_a_fork(monkeypatch):
    monkeypatch.setattr(base, "threads", lambda: 2)
    monkeypatch.setattr(base, "_POOL", None)
    base.parallel_members(_count, 32, [0] * 32)
    pool = base._POOL
    sys_flush()
    pid = os.fork()
    if pid == 0:
        os._exit(0 if base._POOL is None else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0  # the child forgot the inherited pool
    assert base._POOL is pool                        # the parent did not
