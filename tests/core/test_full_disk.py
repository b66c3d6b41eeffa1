"""A full disk (real ENOSPC on a tiny tmpfs, issue 17): one line naming the user's file, exit 1,
the previous outputs intact, no temporary file left.

The commands run in a user + mount namespace (``unshare -rm``) where an 8 MiB tmpfs is
mounted, a first set is written, the disk is filled, and the command is run again.
"""

from __future__ import annotations

import errno
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from heli_sym import fileio

DRIVER = Path(__file__).with_name("full_disk_driver.py")


def _can_unshare() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                           capture_output=True)
    return probe.returncode == 0


needs_tmpfs = pytest.mark.skipif(not _can_unshare(), reason="needs unshare -rm and a tmpfs mount")


def _run(tmp_path, *commands):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    proc = subprocess.run(["unshare", "-rm", sys.executable, str(DRIVER), str(mnt), *commands],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _assert_full_disk(case, mnt_name, folder, first_file):
    assert case["first_rc"] == 0, case["first_err"]
    assert case["before"], "the first set was written"
    lines = case["stderr"].strip().splitlines()
    assert case["rc"] == 1, case["stderr"]
    assert len(lines) == 1 and "Traceback" not in case["stderr"]
    assert "No space left on device" in lines[0]
    assert f"/{mnt_name}/{folder}/{first_file}" in lines[0]  # the user's file, not a temporary name
    assert ".tmp" not in lines[0] and "staging" not in lines[0] and "building" not in lines[0]
    assert case["after"] == case["before"]  # the previous outputs, byte for byte


@needs_tmpfs
def test_simulate_out_on_a_full_disk(tmp_path):
    res = _run(tmp_path, "simulate")
    _assert_full_disk(res["simulate"], "mnt", "simulate", "hover_csmc.npz")
    assert res["stray"] == []


@needs_tmpfs
@pytest.mark.slow
def test_montecarlo_and_report_on_a_full_disk(tmp_path):
    res = _run(tmp_path, "montecarlo", "report")
    _assert_full_disk(res["montecarlo"], "mnt", "montecarlo", "montecarlo_runs.csv")
    _assert_full_disk(res["report"], "mnt", "report", "verification.json")
    assert res["stray"] == []


def test_a_set_failing_on_its_second_file_changes_none(tmp_path, full_disk_at):
    a, b = tmp_path / "a.npz", tmp_path / "a.json"
    a.write_bytes(b"old a")
    b.write_bytes(b"old b")
    full_disk_at(2)
    with pytest.raises(OSError) as exc:
        fileio.atomic_write_set({a: b"new a", b: b"new b"})
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(b)
    assert (a.read_bytes(), b.read_bytes()) == (b"old a", b"old b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.npz"]


def test_atomic_write_names_the_users_file_on_enospc(tmp_path, monkeypatch):
    target = tmp_path / "keep.json"
    target.write_text("old")
    real = fileio.os.replace

    def replace(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device", src)  # the temporary name, as the OS gives it

    monkeypatch.setattr(fileio.os, "replace", replace)
    with pytest.raises(OSError) as exc:
        fileio.atomic_write_text(target, "new")
    monkeypatch.setattr(fileio.os, "replace", real)
    assert exc.value.filename == str(target) and ".tmp" not in str(exc.value)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["keep.json"]


def test_a_set_with_a_folder_where_a_file_goes_changes_nothing(tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "a.json"
    a.write_bytes(b"old a")
    b.mkdir()
    with pytest.raises(OSError) as exc:
        fileio.atomic_write_set({a: b"new a", b: b"new b"})
    assert exc.value.filename == str(b) and exc.value.errno == errno.EISDIR
    assert a.read_bytes() == b"old a" and b.is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.npz"]  # no temporary file


@pytest.mark.parametrize("fault", [OSError(errno.EIO, "Input/output error"), KeyboardInterrupt()])
def test_a_rename_that_fails_half_way_puts_the_old_set_back(tmp_path, monkeypatch, fault):
    """A failed rename, or a Ctrl-C between two, after the first file was replaced: the old set stays."""
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    a.write_bytes(b"old a")
    b.write_bytes(b"old b")  # c is new
    real = fileio.os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 3:  # a and b replaced, c's rename fails
            raise fault
        return real(src, dst)

    monkeypatch.setattr(fileio.os, "replace", replace)
    with pytest.raises(type(fault)) as exc:
        fileio.atomic_write_set({a: b"new a", b: b"new b", c: b"new c"})
    if isinstance(fault, OSError):
        assert exc.value.filename == str(c)
    assert (a.read_bytes(), b.read_bytes(), c.exists()) == (b"old a", b"old b", False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]  # no backup or temporary left


@pytest.mark.parametrize("links", ["refused", "allowed"])
def test_a_half_replaced_set_is_put_back_without_hard_links_and_links_stay_links(tmp_path, monkeypatch, links):
    """Where hard links are refused (vfat), the old files are copied aside; a symbolic link comes back as one."""
    target = tmp_path / "elsewhere.json"
    target.write_bytes(b"old b")
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    a.write_bytes(b"old a")
    b.symlink_to(target)  # the user's b is a link to a file kept elsewhere
    real_replace = fileio.os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 3:
            raise OSError(errno.EIO, "Input/output error")
        return real_replace(src, dst)

    def link(*args, **kwargs):
        raise OSError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(fileio.os, "replace", replace)
    if links == "refused":
        monkeypatch.setattr(fileio.os, "link", link)
    with pytest.raises(OSError):
        fileio.atomic_write_set({a: b"new a", b: b"new b", c: b"new c"})
    assert a.read_bytes() == b"old a" and b.is_symlink() and b.resolve() == target
    assert target.read_bytes() == b"old b" and not c.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "elsewhere.json"]


def test_a_set_whose_old_file_cannot_be_kept_is_not_written(tmp_path, monkeypatch):
    """No hard link and no copy of an old file: the set is refused before any rename."""
    a, b = tmp_path / "a", tmp_path / "b"
    a.write_bytes(b"old a")
    b.write_bytes(b"old b")

    def refuse(*args, **kwargs):
        raise OSError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(fileio.os, "link", refuse)
    monkeypatch.setattr(fileio.shutil, "copy2", refuse)
    with pytest.raises(OSError) as exc:
        fileio.atomic_write_set({a: b"new a", b: b"new b"})
    assert exc.value.filename == str(a) and "previous file" in exc.value.strerror
    assert (a.read_bytes(), b.read_bytes()) == (b"old a", b"old b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]


def test_a_set_of_files_with_names_near_name_max_replaces_them(tmp_path):
    """Temporary and set-aside names are cut, so a 250-byte name (legal) can still be replaced."""
    a = tmp_path / ("a" * 250)
    a.write_bytes(b"old")
    fileio.atomic_write_set({a: b"new", tmp_path / "b": b"b"})
    assert a.read_bytes() == b"new"
    fileio.atomic_write_bytes(a, b"newer")
    assert a.read_bytes() == b"newer" and sorted(p.name for p in tmp_path.iterdir()) == sorted([a.name, "b"])


def test_a_lock_file_a_killed_holder_left_is_swept_once_stale(tmp_path):
    """A writer killed with SIGKILL left an empty .heli-sym-write.lock in the user's --out for good (review)."""
    import fcntl
    import os
    import time

    old = time.time() - fileio.STALE_AFTER_S - 10
    stale, fresh, held, mine = (tmp_path / fileio.WRITE_LOCK, tmp_path / "x.so.lock", tmp_path / "y.so.lock",
                                tmp_path / "poetry.lock")
    for p in (stale, fresh, held, mine):
        p.write_bytes(b"")
    for p in (stale, held, mine):
        os.utime(p, (old, old))
    holder = os.open(held, os.O_RDWR)
    fcntl.flock(holder, fcntl.LOCK_EX)  # a live process's lock (another open file description)
    try:
        removed = fileio.sweep_stale(tmp_path)
    finally:
        os.close(holder)
    assert removed == [stale] and not stale.exists()
    assert fresh.exists() and held.exists() and mine.exists()  # too new, held, not heli-sym's
