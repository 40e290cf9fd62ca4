"""Interruptions: SIGTERM and Ctrl-C raise in the main thread, and wait for the end of a held block."""

import os
import signal
import sys

import pytest

from graspsim.parallel.signals import Terminated, held_interrupts, terminate_interrupts

POSIX = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


@POSIX
@pytest.mark.parametrize("sig, exc", [(signal.SIGTERM, Terminated), (signal.SIGINT, KeyboardInterrupt)])
def test_an_interruption_waits_for_the_end_of_a_held_block(sig, exc):
    done = []
    with pytest.raises(exc):
        with terminate_interrupts():
            with held_interrupts():
                os.kill(os.getpid(), sig)
                for _ in range(1000):  # the handler runs between these bytecodes; it must not raise here
                    pass
                done.append("row")
                with held_interrupts():  # nested: still held
                    done.append("count")
                done.append("after nested")
            done.append("never")  # raised on leaving the outermost held block
    assert done == ["row", "count", "after nested"]


@POSIX
def test_outside_a_held_block_it_raises_at_once_and_handlers_are_restored():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    reached = []
    with pytest.raises(Terminated):
        with terminate_interrupts():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(100000):
                pass
            reached.append(True)
    assert not reached
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    with held_interrupts():  # outside terminate_interrupts nothing is held back or raised
        pass


@POSIX
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the ignored raise itself
def test_an_interruption_swallowed_by_a_destructor_is_raised_at_the_next_held_block():
    class Swallows:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler raises here, inside __del__: Python ignores it
                pass

    steps = []
    with pytest.raises(Terminated):
        with terminate_interrupts():
            Swallows()  # dropped at once: its __del__ runs and the Terminated is lost there
            steps.append("went on")
            with held_interrupts():
                steps.append("row")
            steps.append("never")
    assert steps == ["went on", "row"]
