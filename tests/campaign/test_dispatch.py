"""The task dispatch of a campaign (fault sweep 7b): bounded tasks in flight, lost workers told on stderr."""

from __future__ import annotations

import pytest

from heli_sym.campaign import dispatch


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster, \
            Client(cluster) as c:
        yield c


@pytest.fixture
def submitted(client, monkeypatch):
    """The keys ``client.submit`` was called with, in order."""
    keys: list[str] = []
    real = client.submit

    def counting(*args, **kwargs):
        keys.append(kwargs["key"])
        return real(*args, **kwargs)

    monkeypatch.setattr(client, "submit", counting)
    return keys


def test_a_large_campaign_keeps_a_few_tasks_in_flight_not_all_of_them(client, submitted):
    """All tasks submitted up front grew the client by 25 MB/s on 100,000 runs: now a few per worker at a time."""
    n = 200
    groups = [[i] for i in range(n)]
    in_flight, seen = [], []
    for group, outcome in dispatch.batch_results(client, list, list(range(n)), groups, "bounded-test", workers=2):
        in_flight.append(len(submitted) - len(seen))
        seen.append(group)
        assert outcome == group
    limit = 2 * dispatch.IN_FLIGHT_PER_WORKER
    assert max(in_flight) <= limit, max(in_flight)
    assert in_flight[0] < n  # the first result came before every task was submitted
    assert sorted(g[0] for g in seen) == list(range(n))  # each once
    assert len(submitted) == n


def test_a_failed_batch_is_flown_again_alone_before_the_queue(client, submitted, monkeypatch):
    """The retry one run to a task is kept: a batch that fails whole has its runs flown alone, before the
    groups still queued (two tasks in flight at a time, so the queue is not empty when it fails)."""
    monkeypatch.setattr(dispatch, "IN_FLIGHT_PER_WORKER", 1)
    def picky(specs):
        import time

        if len(specs) > 1 and 3 in specs:
            raise RuntimeError("batch of 3")
        if 3 not in specs:
            time.sleep(0.3)  # [0, 1] still runs when [2, 3] fails: [4, 5] is still queued then
        if specs == [3]:
            raise RuntimeError("run 3")
        return specs

    groups = [[0, 1], [2, 3], [4, 5]]
    counts: dict = {}
    out = dict((tuple(g), o) for g, o in dispatch.batch_results(client, picky, list(range(6)), groups,
                                                                 "alone-test", counts, workers=1))
    assert sorted(out) == [(0, 1), (2,), (3,), (4, 5)]
    assert out[(2,)] == [2] and isinstance(out[(3,)], RuntimeError)
    assert counts["tasks_alone"] == 2
    # with a limit of 2 (its floor), the retries come before [4, 5], which was still queued
    assert submitted.index("alone-test-alone-2-2") < submitted.index("alone-test-4-5"), submitted


def test_waiting_for_local_workers_ends_on_a_signal_or_after_its_bound(monkeypatch):
    """A SIGTERM to the process group killed the starting workers; wait_for_workers then waited for good
    with the signal deferred (fault sweep 7a: 2 hangs in 20 tries)."""
    import signal
    import time

    import pytest

    from heli_sym.campaign import runner
    from heli_sym.errors import ClusterLostError

    class NeverReady:
        calls = 0

        def wait_for_workers(self, n, timeout=None):
            NeverReady.calls += 1
            assert timeout is not None  # never an unbounded wait
            time.sleep(0.01)
            raise TimeoutError("not yet")

    hits: list[int] = []
    t0 = time.monotonic()
    hits.append(signal.SIGTERM)
    runner._await_workers(NeverReady(), 2, hits)  # returns at once: the deferral acts on the signal
    assert time.monotonic() - t0 < 1 and NeverReady.calls == 0
    monkeypatch.setattr(runner, "WORKERS_START_S", 0.05)
    with pytest.raises(ClusterLostError, match=r"2 worker\(s\) did not start in 0.05 s"):
        runner._await_workers(NeverReady(), 2, [])
    assert NeverReady.calls >= 1
