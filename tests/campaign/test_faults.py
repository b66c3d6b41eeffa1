"""Faults around a campaign (issue 17): schedulers that do not answer, lost workers, Ctrl-C, output sets.

Real processes and sockets: a silent TCP listener on 127.0.0.1, a refused port,
a worker process killed mid-run, SIGINT to the command's process group.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from distributed.diagnostics.plugin import WorkerPlugin

from heli_sym.campaign.contact import probe_scheduler
from heli_sym.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "heli_sym", *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=timeout)


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


class Listener:
    """A TCP listener on 127.0.0.1 that accepts every connection and then sends ``reply`` (or nothing)."""

    def __init__(self, reply: bytes | None = None):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.reply = reply
        self.accepted: list[socket.socket] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self._handle(conn)

    def _handle(self, conn: socket.socket) -> None:
        self.accepted.append(conn)
        if self.reply is not None:
            conn.sendall(self.reply)
            conn.close()

    def close(self) -> None:
        self.sock.close()
        for c in self.accepted:
            c.close()


@pytest.fixture
def silent():
    lst = Listener()
    yield lst
    lst.close()


def free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there any more: connecting is refused
    return port


# --------------------------------------------------------------------------
# scheduler contact
# --------------------------------------------------------------------------
def test_montecarlo_on_a_silent_scheduler_ends_with_one_line(silent):
    t0 = time.monotonic()
    proc = run_cli("montecarlo", "--runs", "2", "--duration", "0.2", "--quiet", "--scheduler",
                   f"tcp://127.0.0.1:{silent.port}", timeout=60)  # quiet: no "connecting" lines while it waits
    assert proc.returncode == 2, proc.stderr
    line = one_line_error(proc)
    assert f"127.0.0.1:{silent.port}" in line and "did not answer" in line
    assert silent.accepted, "the listener was never contacted"
    assert time.monotonic() - t0 < 40  # a hang is caught by the subprocess timeout; this bounds the budget


def test_a_refused_scheduler_is_reported_by_the_probe_itself():
    port = free_port()
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="refused"):
        probe_scheduler(f"tcp://127.0.0.1:{port}", timeout=30)
    assert time.monotonic() - t0 < 5  # not retried until the 30 s timeout


@pytest.mark.parametrize("port", [0, 65536, 70000])
def test_a_port_out_of_range_is_refused_before_any_connection(port, monkeypatch):
    import socket

    def no(*a, **k):
        raise AssertionError("connected")  # 70000 would reach port 4464 (the OS keeps 16 bits)

    monkeypatch.setattr(socket, "create_connection", no)
    with pytest.raises(ConfigError, match=f"port {port} is not a TCP port"):
        probe_scheduler(f"tcp://127.0.0.1:{port}", timeout=5)


def test_montecarlo_on_a_refused_scheduler_is_one_line():
    proc = run_cli("montecarlo", "--runs", "2", "--scheduler", f"127.0.0.1:{free_port()}", timeout=60)
    assert proc.returncode == 2
    assert "Connection refused" in one_line_error(proc)


@pytest.mark.parametrize("reply", [b"HTTP/1.1 400 Bad Request\r\n\r\n", b"\x00" * 64, b"",
                                   b"\x03" + b"\x00" * 7 + b"\x00\x00\x00\x00\x00\x00\x00\x10" * 3])
def test_a_peer_that_is_not_a_scheduler_is_one_error(reply):
    lst = Listener(reply)
    try:
        with pytest.raises(ConfigError, match="cannot use the Dask scheduler") as exc:
            probe_scheduler(f"tcp://127.0.0.1:{lst.port}", timeout=5)
    finally:
        lst.close()
    msg = str(exc.value)
    assert len(msg.splitlines()) == 1 and "allocate" not in msg  # huge frame lengths: not a memory error
    if reply.startswith(b"\x03"):
        assert "not the Dask protocol" in msg, msg


def test_a_silent_peer_times_out_in_the_probe(silent):
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="did not answer"):
        probe_scheduler(f"tcp://127.0.0.1:{silent.port}", timeout=1.5)
    assert time.monotonic() - t0 < 10


def test_a_real_scheduler_passes_the_probe():
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=":0") as cluster:
        reply = probe_scheduler(cluster.scheduler_address, timeout=10)
    assert reply["type"] == "Scheduler"


# --------------------------------------------------------------------------
# a worker killed during the warm-up or the runs
# --------------------------------------------------------------------------
def _processing(dask_scheduler=None):
    return {str(k): ts.processing_on.address for k, ts in dask_scheduler.tasks.items()
            if ts.state == "processing" and ts.processing_on is not None}


@pytest.mark.parametrize("phase, runs", [("warm", 6), ("montecarlo-run", 6), ("montecarlo-run", 16)])
def test_a_worker_killed_mid_campaign_has_its_runs_recomputed_once(phase, runs, capfd):
    from distributed import Client

    from heli_sym.campaign import montecarlo
    from heli_sym.campaign.runner import batches, local_cluster

    if runs > 6:  # runs two to a task: the killed task's runs are all flown again
        assert max(len(g) for g in batches([{"controller": "csmc"}] * runs, 2)) == 2
    with local_cluster(2) as cluster, Client(cluster) as client:
        client.wait_for_workers(2)
        pids = client.run(os.getpid)
        box: dict = {}

        def campaign() -> None:
            try:
                # VM flights of 10 s (~0.3 s each) so the killed task is still in flight when the signal lands
                box["res"] = montecarlo("csmc", "hover", runs=runs, seed=3, scheduler=cluster.scheduler_address,
                                        duration=10.0, backend="casadi", progress=False)
            except BaseException as exc:  # noqa: BLE001 - reported by the assertion below
                box["exc"] = exc

        th = threading.Thread(target=campaign, daemon=True)
        th.start()
        victim = None
        deadline = time.monotonic() + 90
        while victim is None and time.monotonic() < deadline and th.is_alive():
            busy = client.run_on_scheduler(_processing)
            hit = next(((k, a) for k, a in busy.items() if k.startswith(phase)), None)
            if hit is not None:
                key, victim = hit
            time.sleep(0.02)
        assert victim is not None, f"no {phase} task was seen running"
        os.kill(pids[victim], signal.SIGKILL)
        th.join(120)
        assert not th.is_alive(), "the campaign did not end after a worker was killed"
    assert "exc" not in box, box.get("exc")
    res = box["res"]
    assert sorted(r["run"] for r in res.rows) == list(range(runs))  # each run once
    assert all(r["status"] == "ok" for r in res.rows), [r["message"] for r in res.rows]
    if phase == "montecarlo-run":  # the runs of the task in flight on the killed worker were flown again elsewhere
        first, last = (int(i) for i in key.rsplit("-", 2)[1:])
        assert all(res.rows[i]["pid"] != pids[victim] for i in range(first, last + 1))
    # fault sweep 7b: the workers in use, not every process seen (a restart made it 3); the loss told once
    assert res.summary["n_workers"] == 2 and res.summary["timing"]["workers_lost"] == 1
    told = [ln for ln in capfd.readouterr().err.splitlines() if "was lost" in ln]
    assert len(told) == 1 and victim in told[0] and "flown again elsewhere" in told[0], told


# --------------------------------------------------------------------------
# outputs written as one set
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def first_set(tmp_path_factory):
    from heli_sym.campaign import montecarlo

    out = tmp_path_factory.mktemp("set")
    res = montecarlo("csmc", "hover", runs=2, seed=0, workers=1, duration=0.5, out_dir=out, progress=False)
    return res, out


def _snapshot(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


def test_a_set_that_fails_while_writing_leaves_the_previous_set_intact(first_set, full_disk_at):
    from heli_sym.campaign import outputs
    from heli_sym.errors import OutputError

    res, out = first_set
    before = _snapshot(out)
    assert "montecarlo_runs.csv" in before and "montecarlo_summary.json" in before
    opened = full_disk_at(3)  # the runs CSV and the table are already written by then
    res.rows[0] = {**res.rows[0], "seed": 99}  # a new set differs from the old one
    with pytest.raises(OutputError, match=r"cannot write .*montecarlo_.*No space left"):
        outputs.write_outputs(res, out)
    assert _snapshot(out) == before  # no new runs.csv beside the old summary, no temporary file
    assert len(opened) == 3


def test_a_set_that_fails_while_writing_leaves_no_new_folder(first_set, full_disk_at, tmp_path):
    from heli_sym.campaign import outputs
    from heli_sym.errors import OutputError

    res, _ = first_set
    out = tmp_path / "new" / "campaign"
    full_disk_at(2)
    with pytest.raises(OutputError):
        outputs.finish(res, out)
    assert list(tmp_path.iterdir()) == []  # neither folder was left behind


def test_a_new_set_replaces_the_old_one_whole(first_set, tmp_path):
    from heli_sym.campaign import outputs

    res, out = first_set
    (out / "notes.txt").write_text("mine")
    (out / "montecarlo_old_extra.png").write_bytes(b"old")  # a file of the previous set the new one lacks
    summary = json.loads((out / "montecarlo_summary.json").read_text())
    summary["files"].append("montecarlo_old_extra.png")
    (out / "montecarlo_summary.json").write_text(json.dumps(summary))
    files = outputs.write_outputs(res, out)
    names = {p.name for p in out.iterdir()}
    assert names == {p.name for p in files} | {"notes.txt"}
    assert "montecarlo_old_extra.png" not in names


# --------------------------------------------------------------------------
# Ctrl-C
# --------------------------------------------------------------------------
@pytest.mark.parametrize("after_spawn_s", [0.0, 3.0])
def test_ctrl_c_to_the_process_group_ends_the_workers_quietly(tmp_path, after_spawn_s):
    import psutil

    out = tmp_path / "out"
    out.mkdir()
    old = {"montecarlo_runs.csv": b"old runs\n", "montecarlo_summary.json": b'{"files": ["montecarlo_runs.csv"]}\n'}
    for name, data in old.items():
        (out / name).write_bytes(data)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "heli_sym", "montecarlo", "--runs", "400", "--duration", "60",
                             "--workers", "2", "--quiet", "--out", str(out)], cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        me, workers = psutil.Process(proc.pid), []
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
            workers = [c for c in me.children() if "spawn_main" in " ".join(c.cmdline())]
            time.sleep(0.05)
        assert len(workers) == 2, "the worker processes did not start"
        time.sleep(after_spawn_s)
        os.killpg(proc.pid, signal.SIGINT)  # what a Ctrl-C in the terminal does
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert err.strip() == "heli-sym: interrupted", err  # no worker traceback
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, "worker processes outlived the command"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old  # the previous set intact


def test_the_teardown_mutes_dask_loggers_between_the_closes_and_restores_them():
    import logging
    from contextlib import ExitStack

    from heli_sym.campaign import runner

    seen = []
    sched = logging.getLogger("distributed.scheduler")
    client = logging.getLogger("distributed.client")  # a child with a level of its own, as dask's config sets
    old_client = client.level
    client.setLevel(logging.WARNING)
    try:
        with ExitStack() as stack:
            before = logging.getLogger("distributed").level
            mute = runner._muted_teardown(stack)
            stack.callback(lambda: seen.append((sched.isEnabledFor(logging.CRITICAL),
                                                client.isEnabledFor(logging.ERROR))))  # a close
            stack.callback(mute)
            assert sched.isEnabledFor(logging.CRITICAL)  # not muted while the campaign runs
        assert seen == [(False, False)]  # both muted during the close
        assert logging.getLogger("distributed").level == before  # restored after it
        assert client.level == logging.WARNING
    finally:
        client.setLevel(old_client)


class _KillOnSeed(WorkerPlugin):
    """A worker plugin (so a restarted worker has it too): the run of ``seed`` ends its worker process."""

    name = "kill-on-seed"

    def __init__(self, seed: int):
        self.seed = seed

    def setup(self, worker) -> None:
        from heli_sym.campaign import tasks

        real, seed = tasks.run_task, self.seed

        def run_task(spec):
            if spec["seed"] == seed:
                os._exit(1)  # a run that crashes its worker, every time
            return real(spec)

        tasks.run_task = run_task


def test_a_run_that_keeps_killing_its_worker_fails_alone_not_with_its_batch():
    """A batch lost with its workers (no Dask retry: allowed-failures 0) is flown again one run to a task."""
    import dask
    from distributed import Client

    from heli_sym.campaign import montecarlo
    from heli_sym.campaign.runner import batches, local_cluster

    runs = 16
    groups = batches([{"controller": "csmc"}] * runs, 2)
    assert [4, 5] in groups  # run 5 (seed 3 + 5) shares its task with run 4
    # one task at a time per worker (no task queued behind the killer on its worker, which
    # would die with it): only the killer's own tasks can fail
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.scheduler.worker-saturation": 1.0}):
        with local_cluster(2) as cluster, Client(cluster) as client:
            client.wait_for_workers(2)
            client.register_plugin(_KillOnSeed(3 + 5))
            res = montecarlo("csmc", "hover", runs=runs, seed=3, scheduler=cluster.scheduler_address,
                             duration=0.5, backend="casadi", progress=False)
    assert [r["run"] for r in res.rows] == list(range(runs))
    bad = {r["run"]: r["message"] for r in res.rows if r["status"] != "ok"}
    assert list(bad) == [5], bad  # run 4, its batch-mate, was flown again alone and finished
    assert res.summary["timing"]["tasks_alone"] == 2


@contextlib.contextmanager
def _external_cluster():
    """A ``dask scheduler`` process and two ``dask worker`` processes; yields (address, scheduler process)."""
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    work = None
    try:
        addr = f"127.0.0.1:{port}"
        work = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nworkers", "2",
                                 "--nthreads", "1", "--no-dashboard"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:  # the scheduler listening, both workers joined
            try:
                with Client(addr, timeout=5) as c:
                    c.wait_for_workers(2, timeout=60)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        yield addr, sched
    finally:
        for p in (sched, work):
            if p is not None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(p.pid, signal.SIGCONT)
                p.kill()
                p.wait(30)


def _when_some_batches_are_done(addr: str, proc: subprocess.Popen | threading.Thread) -> None:
    from distributed import Client

    def run_tasks(dask_scheduler=None):  # local: pickled by value for the scheduler's process
        return {str(k): ts.state for k, ts in dask_scheduler.tasks.items() if str(k).startswith("montecarlo-runs")}

    with Client(addr, timeout=30) as watcher:
        deadline = time.monotonic() + 120
        alive = proc.is_alive if isinstance(proc, threading.Thread) else (lambda: proc.poll() is None)
        seen: set[str] = set()
        while time.monotonic() < deadline and alive():
            now = watcher.run_on_scheduler(run_tasks)
            seen |= set(now)
            # some batches done (in memory, or fetched and forgotten: a few are in flight at a time), most to come
            if sum(1 for k in seen if now.get(k, "memory") == "memory") >= 2:
                return
            time.sleep(0.05)


def test_a_scheduler_lost_mid_campaign_is_one_error_line_and_writes_nothing(tmp_path):
    """Fault sweep 7b: a scheduler killed while batches are queued is one line (exit 1), not a result of error rows."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "mc"
    with _external_cluster() as (addr, sched):
        cmd = subprocess.Popen([sys.executable, "-m", "heli_sym", "montecarlo", "--runs", "160",
                                "--duration", "20", "--backend", "casadi", "--scheduler", addr, "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
        _when_some_batches_are_done(addr, cmd)
        sched.kill()
        stdout, stderr = cmd.communicate(timeout=120)
    assert cmd.returncode == 1, stderr
    lines = [ln for ln in stderr.splitlines() if not ln.startswith("heli-sym montecarlo:")]  # the ticker's counts
    assert "Traceback" not in stderr and "distributed." not in stderr, stderr
    assert len(lines) == 1 and lines[0].startswith("heli-sym: error: the Dask scheduler was lost"), stderr
    assert "run the command again" in lines[0]
    assert stdout == ""  # no summary of error rows
    assert not out.exists()  # nothing written


@pytest.mark.slow
def test_a_scheduler_that_freezes_mid_campaign_is_given_up_not_waited_on(monkeypatch):
    """SIGSTOP on the scheduler: the campaign asks it after a quiet while, gets no answer, ends with one error."""
    from heli_sym.campaign import dispatch, montecarlo
    from heli_sym.errors import ClusterLostError

    monkeypatch.setattr(dispatch, "WATCH_S", 1.0)
    monkeypatch.setattr(dispatch, "CONTACT_TIMEOUT_S", 2.0)
    runs = 160
    with _external_cluster() as (addr, sched):
        box: dict = {}

        def campaign() -> None:
            try:
                box["res"] = montecarlo("csmc", "hover", runs=runs, seed=0, scheduler=addr, duration=20.0,
                                        backend="casadi", progress=False)
            except BaseException as exc:  # noqa: BLE001 - reported by the assertion below
                box["exc"] = exc

        th = threading.Thread(target=campaign, daemon=True)
        th.start()
        _when_some_batches_are_done(addr, th)
        os.kill(sched.pid, signal.SIGSTOP)
        th.join(90)
        assert not th.is_alive(), "the campaign waited on a frozen scheduler"
    assert "res" not in box  # no result of mostly error rows
    assert isinstance(box.get("exc"), ClusterLostError), box.get("exc")
    msg = str(box["exc"])
    assert "\n" not in msg and "stopped answering" in msg and "run the command again" in msg, msg


class _Proxy(Listener):
    """Forwards the first ``n`` TCP connections to ``target`` (host, port); later ones are accepted, then silent."""

    def __init__(self, target: tuple[str, int], n: int):
        self.target, self.n = target, n
        super().__init__()

    @staticmethod
    def _pipe(a: socket.socket, b: socket.socket) -> None:
        with contextlib.suppress(OSError):
            while data := a.recv(65536):
                b.sendall(data)

    def _handle(self, conn: socket.socket) -> None:
        if self.n <= 0:
            return super()._handle(conn)  # accepted, never answered
        self.n -= 1
        up = socket.create_connection(self.target)
        for a, b in ((conn, up), (up, conn)):
            threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()


def test_a_scheduler_that_answers_the_probe_then_goes_silent_is_one_error_in_time():
    """The probe's connections go through, the Client's does not: given up after the timeout, not waited on."""
    from distributed import LocalCluster

    from heli_sym.campaign.contact import open_client

    with LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=":0") as cluster:
        host, port = cluster.scheduler_address.removeprefix("tcp://").rsplit(":", 1)
        proxy = _Proxy((host, int(port)), n=2)  # the probe's TCP connect and its Dask identity request
        t0 = time.monotonic()
        with pytest.raises(ConfigError, match="answered the first contact, then did not answer the client's"):
            open_client(f"tcp://127.0.0.1:{proxy.port}", timeout=1.0, workers_timeout=1.0)
        assert time.monotonic() - t0 < 10
        proxy.close()


def test_a_scheduler_without_workers_says_it_waits_then_fails_in_one_line(capsys):
    from distributed import LocalCluster

    from heli_sym.campaign.contact import FIRST_WORKER_QUIET_S, open_client

    with LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=":0") as cluster:
        t0 = time.monotonic()
        with pytest.raises(ConfigError, match=r"no worker joined in 3 s"):
            open_client(cluster.scheduler_address, timeout=5, workers_timeout=3)
        assert 3 <= time.monotonic() - t0 < 10
    err = capsys.readouterr().err
    assert "has no worker yet: waiting up to 3 s for one" in err and FIRST_WORKER_QUIET_S < 3


def test_a_frozen_worker_has_its_runs_flown_elsewhere_and_is_told(monkeypatch, capfd):
    """Fault sweep 7b: SIGSTOP on a worker mid-run stalled the campaign for good (dask's worker-ttl is 5 min)."""
    from heli_sym.campaign import montecarlo, runner

    monkeypatch.setattr(runner, "WORKER_TTL_S", 2.0)  # dask takes at least 10 heartbeats (5 s)
    runs, victim = 12, None
    with local_cluster_of(runner, 2) as (cluster, client, pids):
        box: dict = {}

        def campaign() -> None:
            try:
                box["res"] = montecarlo("csmc", "hover", runs=runs, seed=3, scheduler=cluster.scheduler_address,
                                        duration=10.0, backend="casadi", progress=False, warmup=False)
            except BaseException as exc:  # noqa: BLE001 - reported by the assertion below
                box["exc"] = exc

        th = threading.Thread(target=campaign, daemon=True)
        th.start()
        try:
            deadline = time.monotonic() + 60
            while victim is None and time.monotonic() < deadline and th.is_alive():
                busy = client.run_on_scheduler(_processing)
                victim = next((a for k, a in busy.items() if k.startswith("montecarlo-run")), None)
                time.sleep(0.02)
            assert victim is not None, "no run task was seen running"
            os.kill(pids[victim], signal.SIGSTOP)
            th.join(60)
            assert not th.is_alive(), "the campaign waited on a frozen worker"
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pids[victim], signal.SIGCONT)
    assert "exc" not in box, box.get("exc")
    res = box["res"]
    assert sorted(r["run"] for r in res.rows) == list(range(runs))  # each run once
    assert all(r["status"] == "ok" for r in res.rows), [r["message"] for r in res.rows]
    err = capfd.readouterr().err
    told = [ln for ln in err.splitlines() if "stopped answering" in ln]
    assert len(told) == 1 and victim in told[0] and "flown again elsewhere" in told[0], err
    assert res.summary["timing"]["workers_unresponsive"] == 1


@contextlib.contextmanager
def local_cluster_of(runner, n: int):
    """A LocalCluster of ``n`` heli-sym workers with a client; yields (cluster, client, pids by address)."""
    from distributed import Client

    with runner.local_cluster(n) as cluster, Client(cluster) as client:
        client.wait_for_workers(n)
        yield cluster, client, client.run(os.getpid)


def test_an_unknown_address_scheme_is_named_not_blamed_on_a_peer():
    """Fault sweep 7b: foo://x said the peer's answer was not the Dask protocol, though there is no peer."""
    proc = run_cli("montecarlo", "--runs", "2", "--duration", "0.2", "--scheduler", "foo://x", timeout=60)
    assert proc.returncode == 2, proc.stderr
    line = one_line_error(proc)
    assert "unknown address scheme 'foo'" in line and "known schemes" in line and "peer" not in line, line


@pytest.mark.parametrize("signum, code, said", [(signal.SIGINT, 130, "heli-sym: interrupted"),
                                                (signal.SIGTERM, 143, "heli-sym: terminated")])
def test_stopping_a_large_campaign_is_one_line_and_leaves_no_process(tmp_path, signum, code, said):
    """Fault sweep 7b: a Ctrl-C on 100,000 runs took > 60 s and ended in Client.__del__'s traceback."""
    import psutil

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "heli_sym", "montecarlo", "--runs", "100000", "--duration", "0.2",
                             "--workers", "2", "--out", str(out)], cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        me, lines = psutil.Process(proc.pid), []
        while proc.poll() is None:  # until the count shows runs done (the ticker's plain lines off a terminal)
            line = proc.stderr.readline()
            lines.append(line)
            if "runs done" in line and not line.split("[", 1)[1].startswith("0/"):
                break
        kids = me.children(recursive=True)
        assert len(kids) >= 2, "the workers did not start"
        (os.killpg if signum == signal.SIGINT else os.kill)(proc.pid, signum)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == code, err
    rest = [ln for ln in err.splitlines() if "runs done" not in ln]
    assert rest == [said], err  # no traceback, no "Task exception was never retrieved"
    _, alive = psutil.wait_procs(kids, timeout=10)
    assert not alive, "processes outlived the command"
    assert not out.exists()
