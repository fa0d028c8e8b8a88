"""Stop signals (radarpose_ros.graph.signals): handlers while a block runs and the previous ones after it,
the main thread only, a first stop that interrupts and a second that cannot, and the SigIgn check."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import pytest

from radarpose_ros.graph.signals import ignores_sigint, interrupt_once, on_signals


def test_on_signals_installs_for_the_block_and_puts_back_what_was_there():
    heard = []
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    with on_signals(lambda signum, frame: heard.append(signum)):
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
    assert heard == [signal.SIGTERM, signal.SIGINT]
    assert {sig: signal.getsignal(sig) for sig in before} == before
    # Also after an exception inside the block.
    with pytest.raises(RuntimeError), on_signals(lambda signum, frame: None):
        raise RuntimeError("inside")
    assert {sig: signal.getsignal(sig) for sig in before} == before


def test_on_signals_leaves_handlers_alone_outside_the_main_thread():
    before = signal.getsignal(signal.SIGTERM)
    failures = []

    def worker():
        try:
            with on_signals(lambda signum, frame: None):
                assert signal.getsignal(signal.SIGTERM) is before
        except BaseException as error:  # noqa: BLE001 (reported below)
            failures.append(error)

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert not failures


def test_interrupt_once_interrupts_the_first_stop_and_ignores_the_next():
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    with on_signals(interrupt_once):
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)  # ignored now: the clean-up goes on
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    assert {sig: signal.getsignal(sig) for sig in before} == before


def test_ignores_sigint_reads_a_process_mask():
    child = subprocess.Popen([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGINT, "
                              "signal.SIG_IGN); print('ready', flush=True); time.sleep(30)"],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        assert ignores_sigint(child.pid)
        assert not ignores_sigint(os.getpid())
    finally:
        child.kill()
        child.wait()
    assert not ignores_sigint(2 ** 22 + 12345)  # no such process: not ignoring
