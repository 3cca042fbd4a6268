"""Shared test helpers."""

import _thread
import contextlib
import signal
import threading

import pytest


@contextlib.contextmanager
def _pressing():
    # Ctrl-C pressed every half second from 1 s on, as a user would keep pressing it, with
    # Python's own SIGINT behaviour installed explicitly (an earlier test or the runner may
    # have changed the handler, and `interrupt_main` does nothing under SIG_IGN or SIG_DFL).
    # One press landing in a window where the interpreter drops it (CI saw this once) must
    # not turn the test into a long run.
    done = threading.Event()

    def handler(signum, frame):
        if not done.is_set():
            raise KeyboardInterrupt

    def press():
        if done.wait(1.0):
            return
        while not done.is_set():
            _thread.interrupt_main()
            done.wait(0.5)

    previous = signal.signal(signal.SIGINT, handler)
    presser = threading.Thread(target=press)
    presser.start()
    try:
        yield
    finally:
        done.set()
        presser.join()
        signal.signal(signal.SIGINT, previous)


@pytest.fixture
def ctrl_c():
    """A context manager that keeps pressing Ctrl-C inside its block, from 1 s on."""
    return _pressing
