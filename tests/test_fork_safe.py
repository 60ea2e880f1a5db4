"""ForkSafeLock: a child forked while the lock is held can take it (a plain Lock would hang)."""

import os
import threading

import pytest

from graspin.fork_safe import ForkSafeLock


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no os.fork here")
def test_a_child_forked_while_another_thread_holds_the_lock_can_take_it():
    lock, plain = ForkSafeLock(), threading.Lock()
    held, release = threading.Event(), threading.Event()

    def hold():
        with lock:
            plain.acquire()
            held.set()
            release.wait(10)
            plain.release()

    thread = threading.Thread(target=hold)
    thread.start()
    held.wait(10)
    pid = os.fork()
    if pid == 0:  # the child: the holding thread does not exist here
        code = 0 if plain.acquire(timeout=0.5) is False else 3  # a plain lock stays held
        with lock:  # the fork-safe one is fresh
            pass
        os._exit(code)
    release.set()
    thread.join()
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
    with lock:  # and the parent's still works
        pass
