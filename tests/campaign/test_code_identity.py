"""A campaign refuses workers that run different heli-sym code (heli_sym.identity)."""

from __future__ import annotations

from pathlib import Path

import pytest

from heli_sym import identity
from heli_sym.campaign import dispatch, runner
from heli_sym.campaign.monte_carlo import montecarlo
from heli_sym.errors import WorkerCodeError


def _tree(root: Path) -> Path:
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text("x = 1\n")
    (root / "sub" / "b.toml").write_text("k = 2\n")
    return root


def test_tree_hash_follows_the_code_files_and_ignores_caches_and_scratch(tmp_path):
    root = _tree(tmp_path / "pkg")
    h0 = identity.tree_hash(root)
    (root / "__pycache__").mkdir()
    (root / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\0junk")
    (root / "notes.txt").write_text("scratch")
    (root / "lib.so").write_bytes(b"\x7fELF")
    assert identity.tree_hash(root) == h0
    (root / "sub" / "b.toml").write_text("k = 3\n")
    h1 = identity.tree_hash(root)
    assert h1 != h0
    (root / "sub" / "b.toml").rename(root / "b.toml")  # same bytes, another place: another code
    assert identity.tree_hash(root) not in (h0, h1)


def test_package_hash_is_this_package_and_stable():
    h = identity.package_hash()
    assert len(h) == 64 and set(h) <= set("0123456789abcdef")  # a SHA-256 in hex
    assert h == identity.tree_hash(Path(identity.__file__).resolve().parent)


def test_run_checked_runs_on_the_same_code_and_refuses_other_code():
    assert identity.run_checked(identity.package_hash(), lambda a, b: a + b, 2, 3) == 5
    with pytest.raises(WorkerCodeError, match="different heli-sym code.*same installation"):
        identity.run_checked("0" * 64, lambda: 1)
    identity.check_same_code(None)  # a sender that sends no hash is not refused


@pytest.fixture()
def foreign_worker():
    """A 1-worker LocalCluster whose worker believes it runs other code (as a worker of another checkout)."""
    from distributed import Client

    cluster = runner.local_cluster(1)
    with cluster, Client(cluster) as client:
        client.wait_for_workers(1)

        def pretend() -> str:
            from heli_sym import identity as ident

            ident.package_hash()
            ident._HASH[0] = "f" * 64
            return ident.package_hash()

        assert set(client.run(pretend).values()) == {"f" * 64}
        yield cluster.scheduler_address, client


def test_a_campaign_on_a_worker_of_other_code_is_one_clear_error(foreign_worker, tmp_path):
    address, _ = foreign_worker
    with pytest.raises(WorkerCodeError) as err:
        montecarlo("csmc", "hover", runs=2, seed=0, scheduler=address, duration=0.05, out_dir=tmp_path / "mc",
                   progress=False)
    msg = str(err.value)
    assert "\n" not in msg and "runs different heli-sym code" in msg and "ffffffffffff" in msg
    assert not (tmp_path / "mc").exists() or not any((tmp_path / "mc").iterdir())


def test_every_task_checks_its_worker_code(foreign_worker):
    """A worker that joins after the campaign's check still refuses its tasks (batch_results)."""
    _, client = foreign_worker
    out = list(dispatch.batch_results(client, list, ["a", "b"], [[0], [1]], "identity-test"))
    assert sorted(g for g, _ in out) == [[0], [1]]
    assert all(isinstance(o, WorkerCodeError) for _, o in out), out
