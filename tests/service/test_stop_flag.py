"""The stop flag's signal handler takes no lock, so a signal can never deadlock the loop it
stops (the flake that once hung ``hsmc replay --loop`` on SIGINT)."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from hsmc.service.zconfig import StopFlag


def _handle_while_holding(lock: threading.Lock, flag: StopFlag) -> threading.Thread:
    """Run the handler in a thread that holds ``lock``: what Python does when a signal lands
    in the main thread while that thread is inside ``Event.wait`` with the lock held."""

    def body() -> None:
        with lock:
            flag._handler(signal.SIGINT, None)

    t = threading.Thread(target=body, daemon=True)
    t.start()
    t.join(2.0)
    return t


def test_handler_does_not_take_the_events_lock() -> None:
    flag = StopFlag()
    t = _handle_while_holding(flag.event._cond._lock, flag)  # Event's Condition(Lock())
    assert not t.is_alive(), "the handler blocked on the lock its own thread holds"
    assert flag.is_set() and flag.signal == signal.SIGINT


def test_a_plain_event_set_in_a_handler_would_deadlock() -> None:
    """The trap itself, so the test above cannot pass for a reason that has gone away."""
    ev = threading.Event()
    lock = ev._cond._lock

    def body() -> None:
        lock.acquire()  # as the interrupted wait holds it
        ev.set()  # blocks: the same thread would need the lock again

    t = threading.Thread(target=body, daemon=True)
    t.start()
    t.join(0.5)
    assert t.is_alive()
    lock.release()  # a plain Lock can be released by another thread: free the daemon
    t.join(2.0)
    assert not t.is_alive()


def test_a_signal_ends_a_long_wait_within_the_poll() -> None:
    flag = StopFlag()
    threading.Timer(0.1, flag._handler, (signal.SIGTERM, None)).start()
    t0 = time.monotonic()
    assert flag.wait(30.0) is True
    assert time.monotonic() - t0 < 0.1 + 10 * StopFlag.POLL  # not the 30 s asked for
    assert flag.signal == signal.SIGTERM


def test_wait_times_out_and_set_by_code_wakes_it() -> None:
    flag = StopFlag()
    assert flag.wait(0.12) is False and not flag.is_set()
    threading.Timer(0.05, flag.set).start()
    assert flag.wait(30.0) is True and flag.signal is None


def test_a_second_signal_stops_the_hard_way() -> None:
    flag = StopFlag()
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        flag.install()
        flag._handler(signal.SIGINT, None)
        with pytest.raises(KeyboardInterrupt):
            flag._handler(signal.SIGINT, None)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_DFL
    finally:
        for s, h in old.items():
            signal.signal(s, h)
