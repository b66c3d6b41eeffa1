"""A campaign's progress lines off a terminal name its stage from its start: the cluster, the warm-up, the files.

No cluster is started: the slow stage is a stand-in that waits until its line is on stderr.
"""

from __future__ import annotations

import io
import sys
import types
from contextlib import contextmanager

import pytest

from heli_sym import progress
from heli_sym.campaign import montecarlo, runner, sweep
from heli_sym.errors import ClusterLostError


def _stderr(monkeypatch) -> io.StringIO:
    """stderr as a StringIO (not a terminal: pytest's capture is one too) and the first line after 0.01 s."""
    stream = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)  # in the test itself: pytest sets its own after the fixtures
    monkeypatch.setattr(runner, "DELAY_S", 0.01)
    monkeypatch.setattr(progress, "TICK_S", 0.05)  # a stage set after the first line is said on the next tick
    return stream


def _cluster_never_up(monkeypatch, wait, stream: io.StringIO, text: str) -> list[bool]:
    """``runner.cluster_client`` stood in for by one that fails once ``text`` is on ``stream`` (or after 10 s)."""
    seen: list[bool] = []

    @contextmanager
    def starting(workers, scheduler):
        seen.append(wait(stream, text))
        raise ClusterLostError("the stand-in cluster never starts")
        yield  # pragma: no cover

    monkeypatch.setattr(runner, "cluster_client", starting)
    return seen


@pytest.mark.parametrize("kind", ["montecarlo", "sweep"])
def test_the_cluster_s_start_is_said_within_the_delay(kind, monkeypatch, said):
    """montecarlo --runs 2 ran 11.5 s without a line: the count started only once the workers were up and warm."""
    stderr = _stderr(monkeypatch)
    seen = _cluster_never_up(monkeypatch, said, stderr, "] starting 1 worker (local cluster)\n")
    run = montecarlo if kind == "montecarlo" else sweep
    with pytest.raises(ClusterLostError):
        run("csmc", "hover", runs=1, workers=1, duration=0.01)
    assert seen == [True] and stderr.getvalue().startswith(f"heli-sym {kind}: [0/"), stderr.getvalue()


def test_the_campaign_s_files_are_a_stage_of_its_progress(monkeypatch, tmp_path, said):
    """The figures and files (seconds) came after the count had closed: silent."""
    from heli_sym.campaign import monte_carlo, outputs

    stderr = _stderr(monkeypatch)
    seen = []

    def slow_files(result, out):
        seen.append(said(stderr, f"drawing the figures, writing the files to {tmp_path}"))
        return []

    monkeypatch.setattr(monte_carlo, "execute", lambda specs, prep, bar, warmup, label: ([], {}))
    monkeypatch.setattr(monte_carlo, "collect", lambda *a: types.SimpleNamespace(summary={}, files=[]))
    monkeypatch.setattr(outputs, "write_outputs", slow_files)
    montecarlo("csmc", "hover", runs=1, workers=1, duration=0.01, out_dir=tmp_path)
    assert seen == [True], stderr.getvalue()


def test_the_reproduction_s_cluster_start_is_said_within_the_delay(monkeypatch, said):
    """reproduce said nothing while its LocalCluster started (seconds, a minute on a busy machine)."""
    from heli_sym.analysis import reproduce_flights
    from heli_sym.analysis.reproduce_space import load_space

    stderr = _stderr(monkeypatch)
    seen = _cluster_never_up(monkeypatch, said, stderr, "] starting 2 workers (local cluster)\n")
    monkeypatch.setattr("heli_sym.campaign.arguments.usable_cores", lambda: 2)
    monkeypatch.setattr(reproduce_flights, "DELAY_S", 0.01)
    flights = reproduce_flights.Flights(load_space(None, quick=True), "casadi", 2, None, False, False)
    flights.tick = True  # off a terminal, progress not turned off
    with pytest.raises(ClusterLostError):
        flights._open(4)
    assert seen == [True], stderr.getvalue()
