"""Two reports installed into one ``--out`` at the same moment: the folder is always one whole report.

Without a lock the two installs' set-asides and renames interleaved (2 rounds in 300
in a harness; once the result had no verification.json).
"""

from __future__ import annotations

import json
import multiprocessing
import shutil
import tempfile
import time
from pathlib import Path

import pytest

from heli_sym.conventions import REPORT_MARKER
from heli_sym.report import build

ROUNDS = 60
pytestmark = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="needs fork")


def _json(tag: str) -> str:
    """A report's JSON as the next install recognises it (:data:`REPORT_MARKER`, its figures listed)."""
    return json.dumps({"about": REPORT_MARKER, build.FIGURE_LIST: ["fig.png"], "tag": tag})


def _html(tag: str) -> str:
    return f"<!-- {REPORT_MARKER} -->{tag}"


def _fake_report(where: Path, tag: str) -> Path:
    """A built report's folder (as ``build_report`` leaves it before the install), every file saying ``tag``."""
    folder = Path(tempfile.mkdtemp(dir=where, prefix=".fake-build-"))
    (folder / build.JSON_NAME).write_text(_json(tag))
    (folder / build.HTML_NAME).write_text(_html(tag))
    (folder / build.FIG_DIR).mkdir()
    (folder / build.FIG_DIR / "fig.png").write_text(tag)
    return folder


def _installer(who: int, out: Path, barrier, failures) -> None:
    for r in range(ROUNDS):
        folder = _fake_report(out.parent, f"{who}-{r}")
        barrier.wait()  # both install at once
        try:
            build._install(folder, out)
        except BaseException as exc:  # noqa: BLE001 - reported to the test
            failures.put(f"round {r}, installer {who}: {exc!r}")
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        barrier.wait()  # the test looks
        barrier.wait()


def test_two_installs_into_one_folder_leave_one_whole_report(tmp_path, monkeypatch):
    real_replace = build.os.replace

    def slow_replace(src, dst):  # a slow file system: the renames of the two installs would interleave
        time.sleep(0.002)
        return real_replace(src, dst)

    monkeypatch.setattr(build.os, "replace", slow_replace)  # inherited by the forked installers
    out = tmp_path / "out"
    ctx = multiprocessing.get_context("fork")
    barrier, failures = ctx.Barrier(3, timeout=120), ctx.Queue()
    installers = [ctx.Process(target=_installer, args=(who, out, barrier, failures)) for who in (0, 1)]
    for p in installers:
        p.start()
    wrong = []
    try:
        for r in range(ROUNDS):
            barrier.wait()
            barrier.wait()
            files = {str(p.relative_to(out)): p.read_text() for p in sorted(out.rglob("*")) if p.is_file()}
            tag = files.get(build.HTML_NAME, "").rpartition("-->")[2]
            whole = {build.JSON_NAME: _json(tag), build.HTML_NAME: _html(tag), f"{build.FIG_DIR}/fig.png": tag}
            if tag not in (f"0-{r}", f"1-{r}") or files != whole:
                wrong.append((r, files))
            barrier.wait()
    finally:
        for p in installers:
            p.join(timeout=60)
            if p.is_alive():
                p.kill()
    assert [p.exitcode for p in installers] == [0, 0]
    assert failures.empty(), failures.get()
    assert wrong == [], wrong[:3]  # every round: one report, all of its files, nothing else (no lock file left)
    assert sorted(p.name for p in out.iterdir()) == sorted([build.JSON_NAME, build.HTML_NAME, build.FIG_DIR])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no build folder or set-aside left
