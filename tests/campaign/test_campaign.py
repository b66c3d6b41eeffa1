"""Robustness campaigns on Dask: Monte Carlo, sweeps, divergence rows, one build per worker, outputs."""

from __future__ import annotations

import csv
import json
import math
import os

import pytest

from heli_sym import campaign, cli, cli_inputs, heap, progress
from heli_sym.campaign import (
    CampaignResult, format_summary, montecarlo, parse_parameter, sweep, valid_parameters,
)
from heli_sym.campaign import runner
from heli_sym.errors import ConfigError, HeliSymError, ParameterError
from heli_sym.params import load_gains


@pytest.fixture(scope="module")
def scheduler():
    """One 2-process LocalCluster shared by the tests of this module (campaigns connect by address)."""
    from distributed import Client

    cluster = runner.local_cluster(2)
    with cluster, Client(cluster) as client:
        client.wait_for_workers(2)
        yield cluster.scheduler_address


@pytest.fixture(scope="module")
def small(scheduler, tmp_path_factory):
    out = tmp_path_factory.mktemp("mc")
    return montecarlo("csmc", "hover", runs=4, seed=0, scheduler=scheduler, duration=1.0, out_dir=out,
                      progress=False), out


def _same_as_csv(want: dict, got: dict) -> bool:
    """A row as written by csv_bytes (floats by repr, None empty, NaN 'nan') against the row in memory."""
    for k, v in want.items():
        if v is None:
            ok = got[k] == ""
        elif isinstance(v, float):
            ok = (math.isnan(v) and got[k] == "nan") or float(got[k]) == v
        else:
            ok = got[k] == str(v)
        assert ok, (k, v, got[k])
    return True


def test_small_montecarlo_rows_table_and_files(small, png_size):
    res, out = small
    assert isinstance(res, CampaignResult) and res.kind == "montecarlo"
    assert [(r["controller"], r["run"], r["seed"]) for r in res.rows] == [("csmc", i, i) for i in range(4)]
    assert all(r["status"] == "ok" and not r["diverged"] for r in res.rows)
    assert all(r["rms_error_x"] > 0 and math.isfinite(r["rms_input_col"]) for r in res.rows)
    (row,) = res.table
    assert row["controller"] == "csmc" and row["runs"] == 4 and row["diverged"] == 0
    xs = [r["rms_error_x"] for r in res.rows]
    assert row["rms_error_x_mean"] == pytest.approx(sum(xs) / 4)
    assert row["rms_error_x_max"] == max(xs) and min(xs) <= row["rms_error_x_p95"] <= max(xs)
    names = sorted(p.name for p in out.iterdir())
    assert {"montecarlo_runs.csv", "montecarlo_table.csv", "montecarlo_summary.json",
            "montecarlo_rms_error_runs.png", "montecarlo_rms_error_box.png"} <= set(names)
    assert not [n for n in names if n.startswith(".") or n.endswith(".tmp")]  # nothing half-written
    pngs = [n[:-4] for n in names if n.endswith(".png")]
    assert pngs and pngs == [n[:-4] for n in names if n.endswith(".svg")]  # an SVG beside every PNG
    with open(out / "montecarlo_runs.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert reader.fieldnames == list(res.rows[0])  # every column, in order
    assert {"controller", "run", "seed", "status", "rms_error_x", "rms_error_y", "rms_input_col"} <= set(rows[0])
    assert len(rows) == 4 and float(rows[2]["rms_error_y"]) == res.rows[2]["rms_error_y"]
    assert all(_same_as_csv(want, got) for want, got in zip(res.rows, rows))
    with open(out / "montecarlo_table.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        table = list(reader)
    assert reader.fieldnames == list(res.table[0]) and len(table) == 1
    assert table[0]["controller"] == "csmc" and int(table[0]["runs"]) == 4
    assert float(table[0]["rms_error_x_mean"]) == row["rms_error_x_mean"]
    summary = json.loads((out / "montecarlo_summary.json").read_text())
    assert summary["n_runs"] == 4 and summary["n_workers"] == 2 and summary["seeds"] == [0, 3]
    assert summary["files"][-1] == "montecarlo_summary.json" and set(summary["files"]) <= set(names)
    for name in ("montecarlo_rms_error_runs.png", "montecarlo_rms_error_box.png"):
        w, h = png_size(out / name)
        assert w >= 200 and h >= 150, (name, w, h)
    assert (out / "montecarlo_runs.parquet").exists() == summary["parquet"]
    text = format_summary(res)
    assert "csmc" in text and "4 runs: 4 ok, 0 diverged" in text


def test_warmup_builds_once_per_worker_and_every_task_reuses_it(small):
    res, _ = small
    s = res.summary
    assert s["compiled_once_per_worker"] is True
    assert all(r["cache_hit"] is True for r in res.rows)  # built in the warm-up, reused by every task
    assert sorted(w["warmup_builds"] for w in s["workers"].values()) == [1, 1]
    # built once, then shipped by its content hash to the other worker (no graph rebuilt there)
    assert [len(r.get("artefact_sha256", "")) for r in s["warmup"]].count(64) == 1
    # every worker's load takes the shipped library by its hash (none rebuilds the graph or the C source)
    loads = [r for r in s["warmup"] if "artefact_sha256" not in r]
    assert len(loads) == len(s["workers"]) and all(r["shipped"] for r in loads)
    assert not any("artefact" in r for r in s["warmup"])  # the bytes stay out of the summary
    assert sum(w["tasks"] for w in s["workers"].values()) == 4
    assert {r["pid"] for r in res.rows} <= {w["pid"] for w in s["workers"].values()}
    assert all(math.isfinite(r["wall_s"]) for r in res.rows)  # recorded (its size is the benchmark's business)


def test_without_warmup_the_first_task_on_each_fresh_worker_builds_and_later_ones_reuse():
    res = montecarlo("csmc", "hover", runs=6, seed=0, workers=2, duration=1.0, warmup=False, progress=False)
    per_worker = res.summary["workers"]
    assert len(per_worker) == 2
    for w in per_worker.values():
        if w["tasks"]:
            assert w["task_builds"] == 1 and w["cache_hits"] == w["tasks"] - 1
    assert sum(not r["cache_hit"] for r in res.rows) == sum(1 for w in per_worker.values() if w["tasks"])
    assert res.summary["compiled_once_per_worker"] is True


def test_same_seed_gives_an_identical_metrics_table(small, scheduler):
    res, _ = small
    again = montecarlo("csmc", "hover", runs=4, seed=0, scheduler=scheduler, duration=1.0, progress=False)
    assert again.metrics_table() == res.metrics_table()
    assert again.table == res.table
    other = montecarlo("csmc", "hover", runs=2, seed=10, scheduler=scheduler, duration=1.0, progress=False)
    assert other.rows[0]["rms_input_col"] != res.rows[0]["rms_input_col"]


def test_diverging_runs_are_rows_and_the_sweep_goes_on(scheduler, tmp_path, png_size):
    # paper-printed surface (Lambda3 = 1) is not Hurwitz and diverges on a clean 10 s hover; Lambda3 = 9 flies
    res = sweep("csmc", "hover", param="surface.Lambda3", values=[1.0, 9.0], gains="paper-printed",
                disturbance="none", duration=10.0, scheduler=scheduler, out_dir=tmp_path, progress=False)
    assert len(res.rows) == 2 and len(res.table) == 2
    bad, good = res.rows
    assert bad["surface.Lambda3"] == 1.0 and bad["diverged"] and bad["status"] == "diverged"
    assert bad["message"].startswith("run stopped at t = ") and math.isnan(bad["rms_error_x"])
    assert good["status"] == "ok" and good["rms_error_x"] < 1.0
    assert res.summary["n_diverged"] == 1 and res.table[0]["diverged"] == 1
    assert res.summary["not_ok"][0]["message"] == bad["message"]
    assert "diverged" in format_summary(res)
    w, h = png_size(tmp_path / "sweep_surface_Lambda3.png")
    assert w >= 200 and h >= 150
    data = json.loads((tmp_path / "sweep_summary.json").read_text())
    assert data["table"][0]["rms_error_x_mean"] is None  # NaN -> null in JSON
    assert data["table"][1]["rms_error_x_mean"] == pytest.approx(good["rms_error_x"])
    with open(tmp_path / "sweep_runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["surface.Lambda3"]) for r in rows] == [1.0, 9.0]
    assert [r["status"] for r in rows] == ["diverged", "ok"] and rows[0]["rms_error_x"] == "nan"
    assert all(_same_as_csv(want, got) for want, got in zip(res.rows, rows))


def test_one_gain_sweep_gives_one_row_per_value(scheduler):
    res = sweep("csmc", "hover", param="csmc.K_P[2]", values=[5.0, 20.0, 40.0], duration=0.5,
                scheduler=scheduler, progress=False)
    assert [r["csmc.K_P[2]"] for r in res.rows] == [5.0, 20.0, 40.0]
    assert [r["csmc.K_P[2]"] for r in res.table] == [5.0, 20.0, 40.0]
    assert all(r["status"] == "ok" for r in res.rows)
    assert len({r["rms_error_z"] for r in res.rows}) == 3  # the gain really changed the flight


def test_two_gain_sweep_is_a_grid_with_a_heat_map(scheduler, tmp_path, png_size):
    res = sweep("csmc", "hover", param="csmc.K_P[2]", values=[5.0, 20.0], param2="surface.lambda4",
                values2=[1.0, 2.0], duration=0.3, scheduler=scheduler, out_dir=tmp_path, progress=False)
    assert [(r["csmc.K_P[2]"], r["surface.lambda4"]) for r in res.table] == [(5, 1), (5, 2), (20, 1), (20, 2)]
    w, h = png_size(tmp_path / "sweep_csmc_K_P_2_x_surface_lambda4_csmc.png")
    assert w >= 200 and h >= 150
    with open(tmp_path / "sweep_table.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [(float(r["csmc.K_P[2]"]), float(r["surface.lambda4"])) for r in table] == [(5, 1), (5, 2), (20, 1), (20, 2)]
    assert all(_same_as_csv(want, got) for want, got in zip(res.table, table))


@pytest.mark.parametrize("param", ["csmc.Kp", "csmc.K_P[3]", "pid.K", "K_P", "csmc.K_psi[0]", "surface.Lambda1[0][1]"])
def test_bad_sweep_parameter_is_a_config_error_listing_valid_names(param):
    with pytest.raises(ConfigError) as info:
        sweep("csmc", "hover", param=param, values=[1.0], duration=0.1)
    msg = str(info.value)
    assert "\n" not in msg and "csmc.K_P[0-2]" in msg and "surface.lambda4" in msg


def test_parameters_parse_and_apply():
    assert parse_parameter("csmc.K_P[2]").index == (2,)
    assert parse_parameter("helicopter.B[0][2]").index == (0, 2)
    assert "ftdo.lambda1[0-3]" in valid_parameters()
    gs = load_gains("default")
    assert parse_parameter("csmc.K_P[2]").apply(gs, 7.0).csmc.K_P == (5.0, 15.0, 7.0)
    assert parse_parameter("surface.Lambda3").apply(gs, 4.0).surface.Lambda3 == (4.0, 4.0, 4.0)
    with pytest.raises(ParameterError, match="helicopter.m"):
        parse_parameter("helicopter.m").apply(gs, -1.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"controller": "pid"}, "unknown controller 'pid'"),
    ({"controller": "csmc,csmc"}, "repeats"),
    ({"runs": 0}, "runs"),
    ({"runs": 2.5}, "runs: expected an integer"),
    ({"seed": -1}, "seed"),
    ({"workers": 0}, "workers"),
    ({"duration": -1.0}, "duration"),
    ({"duration": 4000.0}, "duration"),
    ({"scenario": "mars"}, "not found"),
    ({"gains": "paper-typo"}, "unknown gain set"),
    ({"disturbance": "storm"}, "unknown disturbance"),
    ({"backend": "gpu"}, "unknown backend"),
    ({"runs": 100_000, "duration": 3600.0}, r"3\.6e\+08 s of flight, more than 1e\+07 s; use fewer or shorter"),
    ({"runs": 100_000, "controller": "csmc,smc"}, "200000 runs exceeds 100000; use fewer runs or controllers"),
])
def test_bad_campaign_arguments_fail_before_any_cluster_starts(kwargs, match):
    with pytest.raises(HeliSymError, match=match) as info:
        montecarlo(**{"runs": 2, "duration": 0.1, **kwargs})
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("values, match", [([], "at least one"), ([1.0, float("nan")], r"values\[1\]"),
                                           ([1.0, 1.0], "repeated"), ("1,2", "list of numbers")])
def test_bad_sweep_values(values, match):
    with pytest.raises(ConfigError, match=match):
        sweep("csmc", "hover", param="csmc.K_psi", values=values, duration=0.1)


def test_unwritable_output_folder_fails_before_running(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ConfigError, match="cannot write to output folder"):
        montecarlo("csmc", runs=1, duration=0.1, out_dir=blocker / "sub")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_unreachable_scheduler_is_a_one_line_config_error(monkeypatch, tmp_path):
    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 1.0)
    with pytest.raises(ConfigError, match="cannot use the Dask scheduler") as info:
        montecarlo("csmc", runs=1, duration=0.1, scheduler="tcp://127.0.0.1:9", out_dir=tmp_path / "new" / "out")
    assert "\n" not in str(info.value)
    assert not (tmp_path / "new").exists()  # a campaign that fails creates no (empty) output folder


def test_local_cluster_leaves_this_process_environment_alone():
    from distributed import Client

    before = dict(os.environ)
    cluster = runner.local_cluster(1)
    try:
        assert dict(os.environ) == before  # the nanny's pre-spawn variables are put back
        with Client(cluster) as client:
            env = list(client.run(lambda: {k: os.environ.get(k) for k in ("MALLOC_MMAP_THRESHOLD_",
                                                                           "MALLOC_TRIM_THRESHOLD_")}).values())[0]
            callbacks = list(client.run(lambda dask_worker: sorted(dask_worker.periodic_callbacks)).values())[0]
            applied = list(client.run(lambda: __import__("heli_sym.heap", fromlist=["APPLIED"]).APPLIED[0]).values())
        # heli-sym's heap policy, not the nanny's eager trimming; a variable this process already has (the user's,
        # or one an earlier raw LocalCluster of the suite left behind) is the worker's too
        assert env == {k: before.get(k, v) for k, v in heap.worker_environ().items()}
        assert applied == [True]  # and the preload set the policy itself, whatever the environment said
        assert "heartbeat" in callbacks and "profile" not in callbacks  # the statistical profiler is off
    finally:
        cluster.close()


def test_a_note_is_said_once_for_the_campaign_not_once_per_worker(monkeypatch, capfd):
    """A full compile cache was said by the client and by every worker that compiled (3 lines in reproduce).

    The cluster is started here, so its workers' stderr is this test's (capfd).
    """
    monkeypatch.setattr(progress, "_NOTED", set())
    said, new = "compile cache full (x: No space left on device): compiled into a temporary folder", "a worker's note"
    with runner.cluster_client(2, None) as client:
        progress.note(said)  # the client says it first
        workers = sorted(client.scheduler_info()["workers"])
        for message in (said, new):  # every worker says it too: tasks on each of them
            client.gather([client.submit(progress.note, message, workers=[w], pure=False) for w in workers])
    err = capfd.readouterr().err.splitlines()
    assert len(workers) == 2 and err.count(f"heli-sym: {said}") == 1 and err.count(f"heli-sym: {new}") == 1, err


def _specs(*controllers: str) -> list[dict]:
    return [{"controller": c} for c in controllers]


@pytest.mark.parametrize("n, workers, size", [(1, 2, 1), (7, 2, 1), (8, 2, 1), (16, 2, 2), (32, 2, 4),
                                              (32, 1, 8), (1000, 2, runner.MAX_BATCH), (64, 16, 1)])
def test_batches_group_consecutive_runs_and_leave_every_worker_tasks(n, workers, size):
    groups = runner.batches(_specs(*["csmc"] * n), workers)
    assert [i for g in groups for i in g] == list(range(n))  # every run once, in order
    assert max(len(g) for g in groups) == size
    assert all(g == list(range(g[0], g[-1] + 1)) for g in groups)
    if size > 1:
        assert len(groups) >= workers * runner.TASKS_PER_WORKER


def test_batches_keep_every_nmpc_run_a_task_of_its_own():
    specs = _specs(*["csmc"] * 20, *["mpc"] * 6, *["smc"] * 20, "MPC-OF")
    groups = runner.batches(specs, 1)
    mpc = [g for g in groups if specs[g[0]]["controller"].lower().startswith("mpc")]
    assert len(mpc) == 7 and all(len(g) == 1 for g in mpc)
    assert all(len({specs[i]["controller"].lower().startswith("mpc") for i in g}) == 1 for g in groups)
    assert max(len(g) for g in groups) > 1  # the others are batched
    assert [i for g in groups for i in g] == list(range(len(specs)))


def test_a_batched_campaign_has_one_row_per_run_in_order(scheduler):
    res = montecarlo("csmc", "hover", runs=17, seed=3, scheduler=scheduler, duration=0.05, progress=False)
    assert res.summary["timing"]["tasks"] == len(runner.batches([{"controller": "csmc"}] * 17, 2)) < 17
    assert [r["seed"] for r in res.rows] == list(range(3, 20)) and all(r["status"] == "ok" for r in res.rows)
    assert sum(w["tasks"] for w in res.summary["workers"].values()) == 17  # runs per worker, one row each


# -- command line (heli-sym montecarlo / sweep, defined in heli_sym.cli) -------------------
@pytest.fixture
def campaign_cli():
    """``cli.main``, which defines the campaign subcommands."""
    return cli.main


def test_cli_montecarlo_json_and_exit_code(campaign_cli, scheduler, tmp_path, capsys):
    rc = campaign_cli(["montecarlo", "--runs", "2", "--duration", "0.3", "--scheduler", scheduler,
                       "--out", str(tmp_path), "--json", "-"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["n_runs"] == 2 and data["table"][0]["controller"] == "csmc"
    written = json.loads((tmp_path / "montecarlo_summary.json").read_text())
    assert written["n_runs"] == 2 and written["table"] == data["table"]  # the file says what was printed
    with open(tmp_path / "montecarlo_runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["controller"], int(r["run"]), r["status"]) for r in rows] == [("csmc", 0, "ok"), ("csmc", 1, "ok")]


def test_cli_montecarlo_warns_once_about_gains_that_fail_their_conditions(campaign_cli, scheduler, tmp_path, capsys):
    """Pre-flight warnings ran in simulate and compare only: a campaign flew the printed gains without a word."""
    rc = campaign_cli(["montecarlo", "--runs", "1", "--duration", "0.05", "--scheduler", scheduler,
                       "--gains", "paper-printed", "--controller", "csmc,smc", "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    warn = [ln for ln in err.splitlines() if ln.startswith("heli-sym: warning: the gains fail")]
    assert rc == 0 and len(warn) == 1 and warn[0].endswith("'heli-sym verify'")
    assert warn[0].count("hurwitz.position.x (") == 1  # the surface's failures once, not once per controller
    assert "2 runs: 2 ok, 0 diverged, 0 errors" in out  # one run of each controller
    rc = campaign_cli(["montecarlo", "--runs", "1", "--duration", "0.05", "--scheduler", scheduler,
                       "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert rc == 0 and "the gains fail" not in err
    assert "1 run: 1 ok, 0 diverged, 0 errors" in out  # counted nouns: not "1 runs"


def test_cli_sweep_bad_parameter_exits_2_in_one_line(campaign_cli, capsys):
    assert campaign_cli(["sweep", "--param", "csmc.nope", "--values", "1,2", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown sweep parameter" in err and "Traceback" not in err


def test_cli_sweep_values_syntax(campaign_cli, capsys):
    with pytest.raises(SystemExit) as info:
        campaign_cli(["sweep", "--param", "csmc.K_psi", "--values", "a,b"])
    assert info.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert cli_inputs.number_list("1:3:3") == [1.0, 2.0, 3.0]


def test_default_campaign_for_the_report_is_reproducible(scheduler):
    a = campaign.default_campaign(quick=True, runs=2, duration=0.3, scheduler=scheduler)
    b = campaign.default_campaign(quick=True, runs=2, duration=0.3, scheduler=scheduler)
    assert a == b  # no worker addresses, pids or timings in it
    assert a["controllers"] == campaign.known_controllers() and a["n_runs"] == 2 * len(a["controllers"])
    assert "time:" not in a["text"] and "csmc" in a["text"]
    assert not set(campaign.RUNTIME_SUMMARY_KEYS) & set(a)


def test_throughput_report_prints_the_ratio_against_the_target():
    from heli_sym.analysis.bench_campaign import TARGET_SPEEDUP, format_throughput

    fake = {"runs": 8, "duration": 60.0, "scenario": "maneuver", "controller": "csmc", "cpu_count": 2,
            "target": TARGET_SPEEDUP, "speedup": 1.8, "meets_target": True, "serial_runs_per_s": 5.0,
            "machine_parallelism": 1.95,
            "workers": {w: {"runs_per_s": 5.0 * w * 0.9, "runs_s": 1.0, "startup_s": 0.3, "warmup_s": 1.4,
                            "task_wall_s_mean": 0.2, "compiled_once_per_worker": True} for w in (1, 2)}}
    text = format_throughput(fake)
    assert "1.80x" in text and f">= {TARGET_SPEEDUP:g}x" in text and "met" in text
    near = format_throughput({**fake, "speedup": 1.7992, "meets_target": False})
    assert "1.7992x" in near and "NOT met" in near  # not "1.80x" beside a miss


def test_dask_logs_are_muted_while_a_client_of_a_given_scheduler_is_open(scheduler):
    import logging

    lg = logging.getLogger("distributed.client")
    before = lg.level
    with runner.cluster_client(1, scheduler):
        assert lg.level > logging.CRITICAL and logging.getLogger("distributed").level > logging.CRITICAL
    assert lg.level == before  # restored


def test_off_a_terminal_a_campaign_writes_a_count_line_every_few_seconds(scheduler, monkeypatch, capsys):
    from heli_sym import progress

    made = []

    class Recording(progress.Ticker):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.stages = []
            made.append(self)

        def update(self, n=1):
            self.stages.append(self.stage)
            super().update(n)

    monkeypatch.setattr(progress, "Ticker", Recording)  # what count_bar makes off a terminal
    montecarlo("csmc", "hover", runs=4, seed=0, scheduler=scheduler, duration=0.5)  # progress=None: not a tty
    assert len(made) == 1 and made[0].label == "heli-sym montecarlo" and made[0].done == 4
    assert made[0].stages == [None] * len(made[0].stages) and not made[0]._thread.is_alive()  # counts, then closed
    montecarlo("csmc", "hover", runs=2, seed=0, scheduler=scheduler, duration=0.5, progress=False)
    assert len(made) == 1  # progress=False: no ticker


def test_the_summary_names_the_backend_that_ran_not_the_one_asked(scheduler):
    """A compile that fell back to the VM on the workers was reported as backend c, compiled once per worker."""
    from heli_sym.campaign import format_summary, summary

    res = montecarlo("csmc", "hover", runs=3, seed=0, scheduler=scheduler, duration=0.05, backend="casadi",
                     progress=False)
    assert [r["backend"] for r in res.rows] == ["casadi"] * 3 and res.summary["backend"] == "casadi"
    fell_back = dict(res.summary, backend_requested="c")
    assert "ran on backend casadi (asked: c)" in format_summary(CampaignResult("montecarlo", res.rows, res.table,
                                                                                 fell_back))
    assert summary._backend_ran([{"backend": "c"}, {"backend": "casadi"}], "c") == "mixed"
    assert summary._backend_ran([{"backend": None}], "c") == "c"  # none finished: what was asked


def test_the_summary_records_the_duration_flown_and_the_one_asked(scheduler):
    res = montecarlo("csmc", "hover", runs=2, seed=0, scheduler=scheduler, duration=0.0015, backend="casadi",
                     progress=False)
    assert (res.summary["duration"], res.summary["duration_requested"]) == (0.002, 0.0015)
    from heli_sym.campaign import format_summary

    assert "hover 0.002 s, 2 run(s)" in format_summary(res)
