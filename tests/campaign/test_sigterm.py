"""SIGTERM while dask starts or closes a cluster is held until it is whole (or closed), then delivered once."""

from __future__ import annotations

import os
import signal

import pytest

from heli_sym.campaign import runner


@pytest.fixture
def terms():
    """Record SIGTERMs with a handler of our own (as the command line installs one); put the old one back."""
    got: list[int] = []
    old = signal.signal(signal.SIGTERM, lambda signum, frame: got.append(signum))
    yield got
    signal.signal(signal.SIGTERM, old)


def test_a_sigterm_in_the_block_is_delivered_after_it(terms):
    with runner._signals_deferred(signal.SIGTERM):
        os.kill(os.getpid(), signal.SIGTERM)
        assert terms == []  # held
    assert terms == [signal.SIGTERM]


def test_the_start_block_defers_sigterm_too(terms):
    with pytest.raises(KeyboardInterrupt):
        with runner._signals_deferred(signal.SIGINT, signal.SIGTERM):
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGINT)
            assert terms == []
    assert terms == [signal.SIGTERM]


def test_a_sigterm_during_a_close_lets_the_close_finish(terms):
    closed = []

    class Slow:
        def close(self, timeout):
            os.kill(os.getpid(), signal.SIGTERM)
            closed.append(terms.copy())  # the close goes on past the signal

    runner._close_quietly(Slow())
    assert closed == [[]] and terms == [signal.SIGTERM]
