"""Tests of heli_sym.analysis.reproduce: the study recovers a known assumption, bad spaces fail in one line."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from heli_sym import disk_cache, progress
from heli_sym.analysis import reproduce as rp
from heli_sym.analysis import reproduce_flights as rf
from heli_sym.analysis.reproduce_space import flight_plan, load_space
from heli_sym.cli import main
from heli_sym.conventions import PAPER_CONTROLLERS
from heli_sym.errors import ConfigError
from heli_sym.sim.loop import simulate
from heli_sym.sim.scenario import load_scenario

DURATION = 1.5
SEEDS = (0, 1)
SPACE = f"""
[settings]
duration = {DURATION}
seeds = {list(SEEDS)}

[[assumption]]
name = "initial"
justification = "the paper starts at the origin while z_r = -5"
default = "origin"
[assumption.options]
origin = {{}}
on_reference = {{ initial = {{ position = [0.0, 0.0, -5.0] }} }}

[[assumption]]
name = "delta_scale"
justification = "Delta entries in (-1, 1), no scale"
default = "0.01"
[assumption.options]
"0.01" = {{}}
"0.03" = {{ disturbance = {{ delta_scale = 0.03 }} }}

[[assumption]]
name = "window"
justification = "RMS window not stated"
default = "whole"
[assumption.options]
whole = {{}}
after_1s = {{ settle_s = 0.5 }}
"""
TRUTH = {"initial": "on_reference", "delta_scale": "0.03", "window": "after_1s"}


def _own_tables(initial_z: float, delta_scale: float, settle: float) -> dict:
    """Tables 1-2 computed with simulate() and numpy, independently of the study's bins and cache."""
    sc = load_scenario("maneuver").with_duration(DURATION)
    x0 = list(sc.x0)
    x0[2] = initial_z
    sc = dataclasses.replace(sc, x0=tuple(x0))
    out: dict = {"table1": {}, "table2": {}}
    for c in PAPER_CONTROLLERS:
        vals = []
        for s in SEEDS:
            r = simulate(sc, c, disturbance={"kind": "paper", "delta_scale": delta_scale}, seed=s, backend="c",
                         progress=False)
            keep = r.t >= settle - 1e-9
            sig = np.column_stack([r.x[:, 0:3] - r.P_r, r.x[:, 8] - r.psi_r, r.u])[keep]
            vals.append(np.sqrt(np.mean(sig ** 2, axis=0)))
        m = np.mean(vals, axis=0)
        out["table1"][c] = dict(zip(("x", "y", "z", "psi"), m[:4]))
        out["table2"][c] = dict(zip(("col", "lon", "lat", "ped"), m[4:]))
    return out


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("reproduce")
    space = d / "space.toml"
    space.write_text(SPACE)
    mp = pytest.MonkeyPatch()
    mp.setattr(rf, "flight_cache_dir", lambda: d / "cache")
    paper = _own_tables(-5.0, 0.03, 0.5)
    res = rp.reproduce(str(space), workers=1, backend="c", paper=paper, progress=False)
    yield {"space": space, "paper": paper, "result": res, "dir": d}
    mp.undo()


@pytest.mark.needs_cc
def test_synthetic_paper_table_is_recovered(study):
    res = study["result"]
    assert res["search"] == "full factorial" and len(res["hypotheses"]) == 8
    assert res["best"]["assumptions"] == TRUTH
    assert res["best"]["distance"] < 1e-9  # same flights, RMS from bins vs directly: round-off only
    assert res["default"]["distance"] > 0.3  # the default is off by more than a factor 2 on average
    assert len(res["best"]["cells"]) == 24
    cell = res["best"]["cells"][0]
    assert set(cell) >= {"table", "controller", "column", "printed", "reproduced", "ratio"}
    assert all(math.isclose(c["ratio"], 1.0, rel_tol=1e-9) for c in res["best"]["cells"])
    assert res["conclusions"]["unreproduced"] == []
    assert [c for c in res["conclusions"]["contradictions"] if c["context"] == "best"] == []


@pytest.mark.needs_cc
def test_attribution_names_each_changed_assumption(study):
    res = study["result"]
    att = res["best"]["attribution"]
    assert set(att["assumptions"]) == set(TRUTH)
    for a, e in att["assumptions"].items():
        assert e["option"] == TRUTH[a]
        assert e["reverted"]["distance"] > res["best"]["distance"]  # reverting any true assumption hurts
        assert set(e["applied_alone"]["columns"]) == {f"{t}.{c}" for t, c in rp.COLUMNS}
    # the start on the reference is what fixes CSMC's z: the top cause of table1.z
    assert att["ranked_causes"]["table1.z"][0]["assumption"] == "initial"


@pytest.mark.needs_cc
def test_rerun_reads_the_cache_and_gives_the_same_result(study, monkeypatch):
    monkeypatch.setattr(rf, "flight_cache_dir", lambda: study["dir"] / "cache")
    again = rp.reproduce(str(study["space"]), workers=1, backend="c", paper=study["paper"], progress=False)
    assert again["flights"]["flown"] == 0 and again["flights"]["cached"] == 4 * 3 * len(SEEDS)
    assert [h["distance"] for h in again["hypotheses"]] == [h["distance"] for h in study["result"]["hypotheses"]]


def test_damaged_flight_records_are_flown_again_with_one_line(study, monkeypatch, tmp_path, capsys):
    """A cached flight is trusted only with its checksum and the shape of a flight record."""
    import shutil

    from heli_sym import jit

    cache = tmp_path / "cache"
    shutil.copytree(study["dir"] / "cache", cache)
    monkeypatch.setattr(rf, "flight_cache_dir", lambda: cache)
    monkeypatch.setattr(progress, "_NOTED", set())
    entries = sorted(p for p in cache.glob("*.json"))
    assert len(entries) == 4 * 3 * len(SEEDS) and all(jit.entry_state(p) == "ok" for p in entries)
    entries[0].write_text(entries[0].read_text().replace("1", "7"))  # parses, but is not what was flown
    assert disk_cache.write_cached(entries[1], b'{"status": "ok"}')  # trusted bytes, not a flight record
    rec = json.loads(entries[2].read_text())
    rec["sums"] = [[str(v) for v in row] for row in rec["sums"]]  # numbers as strings: a TypeError traceback
    assert disk_cache.write_cached(entries[2], json.dumps(rec).encode())
    rec = json.loads(entries[3].read_text())
    rec["sums"] = [row[:5] for row in rec["sums"]]  # short rows: NaN distances, silently
    assert disk_cache.write_cached(entries[3], json.dumps(rec).encode())
    capsys.readouterr()
    again = rp.reproduce(str(study["space"]), workers=1, backend="c", paper=study["paper"], progress=False)
    err = capsys.readouterr().err
    assert again["flights"]["flown"] == 4 and again["flights"]["cached"] == len(entries) - 4
    assert f"{entries[0]} fails its checksum" in err
    assert all(f"{e} is not a flight record" in err for e in entries[1:4]), err
    assert [h["distance"] for h in again["hypotheses"]] == [h["distance"] for h in study["result"]["hypotheses"]]
    assert all(jit.entry_state(p) == "ok" for p in entries)


def test_swapped_flight_records_are_flown_again_and_an_unwritable_cache_is_said(study, monkeypatch, tmp_path, capsys):
    """Two records swapped with their checksums were trusted: a wrong study, exit 0 (fault sweep 6)."""
    import shutil

    cache = tmp_path / "cache"
    shutil.copytree(study["dir"] / "cache", cache)
    monkeypatch.setattr(rf, "flight_cache_dir", lambda: cache)
    monkeypatch.setattr(progress, "_NOTED", set())
    a, b = sorted(cache.glob("*.json"))[:2]
    for name in (a.name, a.name + ".sha256"):
        tmp = tmp_path / name
        (cache / name).rename(tmp)
        (b.parent / name.replace(a.stem, b.stem)).rename(cache / name)
        tmp.rename(b.parent / name.replace(a.stem, b.stem))
    assert json.loads(a.read_text())["key"] == b.stem  # the swap: whole, checksummed, someone else's
    capsys.readouterr()
    again = rp.reproduce(str(study["space"]), workers=1, backend="c", paper=study["paper"], progress=False)
    err = capsys.readouterr().err
    assert again["flights"]["flown"] == 2 and f"{a} holds another flight's record" in err
    assert [h["distance"] for h in again["hypotheses"]] == [h["distance"] for h in study["result"]["hypotheses"]]
    # a cache folder that cannot be written is said once, and the study still runs
    blocked = tmp_path / "blocked"
    blocked.write_text("a file where the cache folder goes")
    monkeypatch.setattr(rf, "flight_cache_dir", lambda: blocked / "reproduce")
    monkeypatch.setattr(progress, "_NOTED", set())
    rp.reproduce(str(study["space"]), workers=1, backend="c", paper=study["paper"], progress=False)
    err = capsys.readouterr().err
    assert err.count("cannot be written: these flights are flown again next time") == 1, err


@pytest.mark.needs_cc
def test_fully_cached_study_starts_no_cluster(study, monkeypatch):
    """The default (a LocalCluster) is only started when a flight is missing."""
    from heli_sym.campaign import runner

    def no_cluster(workers):
        raise AssertionError("a LocalCluster was started for a fully cached study")

    monkeypatch.setattr(rf, "flight_cache_dir", lambda: study["dir"] / "cache")
    monkeypatch.setattr(runner, "local_cluster", no_cluster)
    again = rp.reproduce(str(study["space"]), workers=2, backend="c", paper=study["paper"], progress=False)
    assert again["flights"]["flown"] == 0 and again["flights"]["executor"] == "none: every flight was cached"
    assert again["timing"]["cluster_startup_s"] is None and "cluster_startup_s" not in again["flights"]


@pytest.mark.needs_cc
def test_existing_scheduler_gives_the_local_distances(study, tmp_path, monkeypatch, capsys):
    """Flown on the worker of a real LocalCluster started here (not this process): same distances."""
    from distributed import LocalCluster

    monkeypatch.setattr(rf, "flight_cache_dir", lambda: tmp_path / "cache")
    with LocalCluster(n_workers=1, processes=True, threads_per_worker=1, dashboard_address=":0") as cluster:
        res = rp.reproduce(str(study["space"]), scheduler=cluster.scheduler_address, backend="c",
                           paper=study["paper"], progress=False)
    assert res["flights"]["flown"] == 4 * 3 * len(SEEDS) and res["flights"]["cached"] == 0
    assert res["flights"]["executor"] == f"dask.distributed scheduler {cluster.scheduler_address}"
    assert [h["distance"] for h in res["hypotheses"]] == [h["distance"] for h in study["result"]["hypotheses"]]
    assert res["best"]["assumptions"] == TRUTH
    err = capsys.readouterr().err
    assert "reproduce: default (1 hypothesis to fly)" in err and "dask.distributed scheduler" in err


@pytest.mark.needs_cc
def test_default_local_cluster_gives_the_in_process_distances(study, tmp_path, monkeypatch):
    """workers=2 (the default) flies on a LocalCluster of the campaign machinery, capped to the cores."""
    from heli_sym.campaign.arguments import usable_cores

    monkeypatch.setattr(rf, "flight_cache_dir", lambda: tmp_path / "cache")
    res = rp.reproduce(str(study["space"]), backend="c", paper=study["paper"], progress=False)
    n = min(2, usable_cores())
    assert res["flights"]["flown"] == 4 * 3 * len(SEEDS)
    assert res["flights"]["executor"] == (f"dask LocalCluster ({n} workers)" if n > 1 else "in-process")
    assert [h["distance"] for h in res["hypotheses"]] == [h["distance"] for h in study["result"]["hypotheses"]]


def test_unreachable_scheduler_is_one_line_exit_2(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = main(["reproduce", "--quick", "--no-cache", "--scheduler", f"tcp://127.0.0.1:{port}",
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "Traceback" not in "\n".join(err)
    assert "cannot use the Dask scheduler" in err[-1] and not (tmp_path / "out").exists()


@pytest.mark.needs_cc
def test_contradictory_rows_are_reported(study, monkeypatch):
    """CSMC's rows from the on-reference start, SMC's from the origin: no one initial state fits both."""
    monkeypatch.setattr(rf, "flight_cache_dir", lambda: study["dir"] / "cache")
    mixed = _own_tables(0.0, 0.03, 0.5)
    paper = {t: {**mixed[t], "csmc": study["paper"][t]["csmc"]} for t in ("table1", "table2")}
    res = rp.reproduce(str(study["space"]), workers=1, backend="c", paper=paper, progress=False)
    assert res["flights"]["flown"] == 0
    found = [c["options"] for c in res["conclusions"]["contradictions"] if c["assumption"] == "initial"]
    assert any("table1 csmc z" in [c["cell"] for c in g.get("on_reference", [])]
               and "table1 smc z" in [c["cell"] for c in g.get("origin", [])] for g in found), found


@pytest.mark.needs_cc
def test_figures_are_drawn(study):
    from heli_sym.plots.campaign import figure_png
    from heli_sym.plots.reproduce import reproduce_figures

    figs = reproduce_figures(study["result"])
    assert set(figs) == {"reproduce_distance", "reproduce_ratios"}
    assert all(figure_png(f).startswith(b"\x89PNG") for f in figs.values())


def test_ratio_heat_map_cells_are_readable():
    """Black 1.6e+02 on dark red was unreadable: dark cells get white text, big ratios whole numbers."""
    from heli_sym.plots.reproduce import DARK_LOG10, ratio_heatmap

    from heli_sym.plots.reproduce import _ratio_text

    assert [_ratio_text(r) for r in (160.3, 2.5, 0.0131, 1e6)] == ["160", "2.5", "0.013", "1e+06"]
    cells = [{"controller": "csmc", "column": c, "ratio": r} for c, r in (("x", 160.3), ("y", 0.0131), ("z", 1.9))]
    cells.append({"controller": "csmc", "column": "psi", "ratio": None})
    fig = ratio_heatmap({"default": {"cells": cells, "distance": 1.0}, "best": {"cells": cells, "distance": 0.5}})
    texts = {t.get_text(): t.get_color() for t in fig.axes[0].texts}
    assert texts == {"160": "white", "0.013": "white", "1.9": "black", "div": "black"}
    assert abs(math.log10(1.9)) < DARK_LOG10 < abs(math.log10(0.0131))


def test_default_space_is_valid_and_quick_has_eight_hypotheses():
    full = load_space()
    assert {a.name for a in full.assumptions} >= {"lambda", "initial", "delta_scale", "gust", "window", "endo_poles"}
    assert all(a.justification and a.default in a.options for a in full.assumptions)
    assert full.size() > full.max_factorial  # the full study uses coordinate descent
    quick = load_space(quick=True)
    assert 8 <= quick.size() <= quick.max_factorial and len(quick.seeds) >= 3


def test_ftdo_discretization_is_an_assumption_and_part_of_the_flight_key():
    from heli_sym.analysis.reproduce_space import flight_plan

    space = load_space()
    a = next(a for a in space.assumptions if a.name == "ftdo_discretization")
    assert a.default == "explicit-euler" and set(a.options) == {"explicit-euler", "implicit"}
    implicit = flight_plan(space, {**space.default, "ftdo_discretization": "implicit"})
    assert implicit["gains"]["ftdo"]["discretization"] == "implicit"
    flights = rf.Flights(space, "casadi", 1, None, False, False)
    base = flight_plan(space, space.default)
    # CSMC's observers change, so its cached flight must not be reused; SMC has no FTDO: same flight
    assert flights.spec(base, "csmc", 0)[0] != flights.spec(implicit, "csmc", 0)[0]
    assert flights.spec(base, "smc", 0)[0] == flights.spec(implicit, "smc", 0)[0]


BAD = {
    "unknown effect": ('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                       '[assumption.options]\nx = { wind = 1 }\n', "unknown key 'wind'"),
    "default not an option": ('[[assumption]]\nname="a"\njustification="j"\ndefault="y"\n'
                              '[assumption.options]\nx = {}\n', "is not one of its options"),
    "bad gain key": ('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                     '[assumption.options]\nx = { gains = { surface = { Lambda9 = 1 } } }\n',
                     "assumption 'a'.options.x.gains: surface.Lambda9: unknown key 'Lambda9'"),
    "unknown gain table": ('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                           '[assumption.options]\nx = { gains = { nosuch = { K_P = 1 } } }\n',
                           "assumption 'a'.options.x.gains: unknown table [nosuch]"),
    "settle too long": ('[settings]\nduration = 2.0\n[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                        '[assumption.options]\nx = { settle_s = 5.0 }\n', "settle_s"),
    # the window starts at round(settle_s / 0.5 s): 3.9999999998 bins rounded to 4, the end of a 2 s run's samples
    "settle rounded past the samples": ('[settings]\nduration = 2.0\n[[assumption]]\nname="a"\njustification="j"\n'
                                        'default="x"\n[assumption.options]\nx = { settle_s = 1.9999999999 }\n',
                                        "options.x.settle_s: must be a multiple of 0.5 s whose window holds samples of "
                                        "the run's 2 s (at most 1.5 s), got 1.9999999999"),
    "settle below a duration that flies no later sample": (
        '[settings]\nduration = 2.0004\n[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
        '[assumption.options]\nx = { settle_s = 2.0 }\n', "(at most 1.5 s), got 2"),  # 2000 samples, the last at 1.999 s
    "bad delta": ('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                  '[assumption.options]\nx = { disturbance = { delta_scale = -1 } }\n', "delta_scale"),
    "no assumptions": ("[settings]\nseeds = [0]\n", "at least one [[assumption]]"),
    "malformed": ("[[assumption]\n", "is not valid TOML"),
    "bad seeds": ('[settings]\nseeds = [0, 0]\n', "repeated seed"),
    "too many seeds": (f'[settings]\nseeds = {list(range(65))}\n', "65 seeds, at most 64"),
    "huge factorial": ('[settings]\nmax_factorial = 1000000000000\n[[assumption]]\nname="a"\njustification="j"\n'
                       'default="x"\n[assumption.options]\nx = {}\n', "max_factorial: must be <= 1024"),
    "too many options": ('[[assumption]]\nname="a"\njustification="j"\ndefault="o0"\n[assumption.options]\n'
                         + "".join(f"o{i} = {{}}\n" for i in range(33)), "33 options, at most 32"),
    "too much flight": (f'[settings]\nseeds = {list(range(64))}\nduration = 3600.0\n'
                        + "".join(f'[[assumption]]\nname="a{i}"\njustification="j"\ndefault="o0"\n[assumption.options]\n'
                                  + "".join(f"o{k} = {{}}\n" for k in range(4)) for i in range(4)),
                        # 89 hypotheses (1 + 3 passes x 16 options, 2 x 16 neighbours, 8 attributions) x 64 seeds x 3
                        "could fly 17088 flights of 3600 s, more than 1e+07 s of flight"),
    "option name with a control character": ('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                                             '[assumption.options]\n"x\\u0007" = {}\nx = {}\n', "control character"),
    "justification with a control character": ('[[assumption]]\nname="a"\njustification="j\\u001b[31m"\ndefault="x"\n'
                                               '[assumption.options]\nx = {}\n', "justification: control character"),
    "justification too long": ('[[assumption]]\nname="a"\njustification="' + "j" * 2001 + '"\ndefault="x"\n'
                               '[assumption.options]\nx = {}\n', "at most 2000 characters"),
    "settings not a table": ('settings = "x"\n', "settings"),
    "settings a number": ("settings = 5\n", "settings"),
    "default a list": ('[[assumption]]\nname="a"\njustification="j"\ndefault=[1]\n[assumption.options]\nx = {}\n',
                       "is not one of its options"),
    "quick of lists": ('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\nquick=[[1]]\n'
                       '[assumption.options]\nx = {}\n', "quick: expected a list of its options"),
    "unknown scenario": ('[settings]\nscenario = "nosuch"\n[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                         '[assumption.options]\nx = {}\n', "settings.scenario: scenario 'nosuch' not found"),
    "initial of 2 numbers": ('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                             '[assumption.options]\nx = { initial = { attitude = [0.0, 0.1] } }\n',
                             "assumption 'a'.options.x.initial.attitude: expected a list of 3 numbers"),
    "initial expression with t": ('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                                  '[assumption.options]\nx = { initial = { attitude = [0.0, 0.0, "t/2"] } }\n',
                                  "initial.attitude[2]"),
    "too many assumptions": ("".join(f'[[assumption]]\nname="a{i}"\njustification="j"\ndefault="x"\n'
                                     '[assumption.options]\nx = {}\n' for i in range(17)), "17 assumptions, at most 16"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_space_is_one_line_exit_2(case, tmp_path, capsys):
    text, needle = BAD[case]
    p = tmp_path / "space.toml"
    p.write_text(text)
    code = main(["reproduce", "--space", str(p), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert needle in err and str(p) in err
    assert not (tmp_path / "out").exists()  # nothing half-written
    with pytest.raises(ConfigError):
        load_space(p)


def test_space_initial_state_takes_a_scenarios_expressions(tmp_path):
    """``initial`` in a space reads what a scenario's ``[initial]`` reads: numbers or constant expressions."""
    p = tmp_path / "space.toml"
    p.write_text('[[assumption]]\nname="a"\njustification="j"\ndefault="x"\n'
                 '[assumption.options]\nx = { initial = { attitude = [0.0, 0.0, "pi/2"], position = [1, 2, 3] } }\n')
    space = load_space(p)
    plan = flight_plan(space, {"a": "x"})
    assert plan["x0"][8] == pytest.approx(math.pi / 2, abs=0) and plan["x0"][0:3] == [1.0, 2.0, 3.0]


def test_missing_space_file_and_bad_workers(tmp_path, capsys):
    assert main(["reproduce", "--space", str(tmp_path / "nope.toml")]) == 2
    assert "No such file" in capsys.readouterr().err
    assert main(["reproduce", "--workers", "0", "--out", str(tmp_path / "o")]) == 2
    assert "--workers" in capsys.readouterr().err


def _kill_smc_plugin():
    from distributed.diagnostics.plugin import WorkerPlugin

    class KillOnSMC(WorkerPlugin):
        """Every SMC flight ends its worker process (restarted workers get the plugin too)."""

        name = "kill-on-smc"

        def setup(self, worker) -> None:
            import os as _os

            from heli_sym.analysis import reproduce_flights as _rp

            real = _rp.fly

            def fly(spec):
                if spec["controller"] == "smc":
                    _os._exit(1)
                return real(spec)

            _rp.fly = fly

    return KillOnSMC()


def test_a_flight_that_keeps_killing_its_worker_ends_the_study_with_one_line(study, tmp_path, monkeypatch, capsys):
    """The study cannot be judged without it: one line naming the flight, exit 1; the other flights are cached."""
    import dask
    from distributed import Client, LocalCluster

    cache = tmp_path / "cache"
    monkeypatch.setattr(rf, "flight_cache_dir", lambda: cache)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.scheduler.worker-saturation": 1.0}):
        with LocalCluster(n_workers=1, processes=True, threads_per_worker=1, dashboard_address=":0") as cluster, \
                Client(cluster) as client:
            client.register_plugin(_kill_smc_plugin())
            code = main(["reproduce", "--space", str(study["space"]), "--scheduler", cluster.scheduler_address,
                         "--backend", "casadi", "--out", str(tmp_path / "out")])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("heli-sym: error")]
    assert code == 1 and len(err) == 1, err
    assert "the smc flight of seed" in err[0] and "KilledWorker" in err[0] and "run the command again" in err[0]
    assert not (tmp_path / "out").exists()
    assert len(list(cache.glob("*.json"))) >= 1  # the flights that finished stay cached


@pytest.mark.parametrize("n, k, passes, factorial", [(4, 10, 1, 1), (6, 10, 1, 1), (16, 32, 1, 1), (8, 32, 3, 1),
                                                     (3, 3, 3, 64), (5, 2, 2, 1)])
def test_max_hypotheses_bounds_what_a_study_evaluates(n, k, passes, factorial):
    """Every distinct hypothesis of the real search, neighbourhoods and attribution, counted on a stand-in study."""
    from heli_sym.analysis.reproduce_space import Assumption, Space

    assumptions = tuple(Assumption(f"a{i}", "j", {f"o{j}": {} for j in range(k)}, "o0", ()) for i in range(n))
    space = Space("x", load_scenario("hover"), (0,), assumptions, factorial, passes)

    class Study:  # the best option of every assumption is its last one: the search moves every assumption
        def __init__(self):
            self.space, self.seen = space, {}

        def evaluate(self, hyps, label):
            out = []
            for h in hyps:
                d = float(sum(h[a.name] != f"o{k - 1}" for a in assumptions))
                rec = self.seen.setdefault(tuple(sorted(h.items())),
                                           {"assumptions": dict(h), "distance": d, "columns": {"c": d}})
                out.append(rec)
            return out

    study = Study()
    rp._steps(study)
    assert len(study.seen) <= space.max_hypotheses()


def test_a_scenario_file_named_in_a_space_is_found_beside_the_space(tmp_path, monkeypatch):
    """settings.scenario = "s.toml" was read from the working directory, not from the space file's folder."""
    d = tmp_path / "study"
    d.mkdir()
    (d / "s.toml").write_text('name = "beside"\nduration = 2.0\n[reference]\nx = "0"\ny = "0"\nz = "-5"\npsi = "0"\n')
    (d / "space.toml").write_text('[settings]\nscenario = "s.toml"\nseeds = [0]\n[[assumption]]\nname="a"\n'
                                  'justification="j"\ndefault="x"\n[assumption.options]\nx = {}\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert load_space(d / "space.toml").scenario.name == "beside"
    (d / "space.toml").write_text((d / "space.toml").read_text().replace('"s.toml"', f'"{d / "s.toml"}"'))
    assert load_space(d / "space.toml").scenario.name == "beside"  # an absolute path is itself


def test_the_settle_rule_is_the_flights_bins():
    """A space's settle_s is valid where its window holds samples of the flight: the bins fly() sums in."""
    from heli_sym.analysis.reproduce_space import BIN_S, bin_index, flight_bins, window_bin
    from heli_sym.conventions import H

    for duration in (0.5, 1.999, 2.0, 2.0004, 2.0006, 60.0):
        sc = load_scenario("maneuver").with_duration(duration)
        t = np.arange(sc.n_steps) * H  # a flight's sample times (SimulationResult.t)
        counts = np.bincount(bin_index(t))
        assert len(counts) == flight_bins(sc) and counts.min() >= 1, duration
    assert flight_bins(load_scenario("maneuver").with_duration(2.0006)) == 5  # its sample at t = 2 s opens a bin
    assert [window_bin(s) for s in (0.0, 0.5, 1.9999999999, 2.0)] == [0, 1, 4, 4] and BIN_S == 0.5


def test_a_reproduced_zero_counts_as_far_as_a_diverged_cell():
    """A cell whose RMS is exactly 0 (no disturbance: no y or psi error) was math.log10(0): a ValueError."""
    from types import SimpleNamespace

    def cell(column, reproduced):
        return {"table": "table1", "controller": "csmc", "column": column, "printed": 0.5,
                "reproduced": reproduced, "ratio": None if reproduced is None else reproduced / 0.5}

    zero, diverged, exact = cell("y", 0.0), cell("psi", None), cell("x", 0.5)
    d, cols = rp.cells_distance([zero, diverged, exact])
    assert cols == {"table1.y": rp.DIVERGED_PENALTY, "table1.psi": rp.DIVERGED_PENALTY, "table1.x": 0.0}
    assert d == pytest.approx(2 * rp.DIVERGED_PENALTY / 3)
    a = {"assumptions": {"dist": "off"}, "cells": [zero, exact]}
    b = {"assumptions": {"dist": "on"}, "cells": [cell("y", 0.5), cell("x", 0.0)]}
    concl = rp._conclusions(SimpleNamespace(order=[a, b]), {"best": {"dist": {"off": a, "on": b}}})
    assert concl["unreproduced"] == []  # each cell is exact under one option
    (contra,) = concl["contradictions"]
    assert {o: [c["cell"] for c in g] for o, g in contra["options"].items()} == {
        "on": ["table1 csmc y"], "off": ["table1 csmc x"]}


@pytest.mark.needs_cc
def test_a_study_whose_cells_are_zero_ends_with_its_results_and_figures(tmp_path, monkeypatch, capsys):
    """No disturbance: the y, psi and lat cells' RMS is exactly 0; reproduce ended in 'math domain error'."""
    monkeypatch.setattr(rf, "flight_cache_dir", lambda: tmp_path / "cache")
    space = tmp_path / "space.toml"
    space.write_text('[settings]\nscenario = "maneuver"\nduration = 1.0\nseeds = [0]\n[[assumption]]\nname = "dist"\n'
                     'justification = "no disturbance"\ndefault = "off"\n[assumption.options]\n'
                     'off = { disturbance = { kind = "none" } }\n')
    out = tmp_path / "out"
    assert main(["reproduce", "--space", str(space), "--workers", "1", "--out", str(out)]) == 0
    res = json.loads((out / "reproduce.json").read_text())
    zeros = [c for c in res["default"]["cells"] if c["reproduced"] == 0.0]
    assert zeros and all(c["ratio"] == 0.0 for c in zeros)
    assert res["default"]["columns"]["table1.y"] == rp.DIVERGED_PENALTY
    assert (out / "reproduce_ratios.png").exists() and "Traceback" not in capsys.readouterr().err
