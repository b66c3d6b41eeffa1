"""Run inside ``unshare -rm``: mount a tiny tmpfs, write a first set, fill the disk, write again.

Prints one JSON object: for each command its exit code, stderr, the files of its output
folder before and after (name -> sha256) and the stray temporary names left on the mount.
Used by tests/core/test_full_disk.py (real ENOSPC, real processes).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MNT = Path(sys.argv[1])


def run(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "heli_sym", *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=300)


def report(out: Path) -> subprocess.CompletedProcess:
    code = ("import sys; from heli_sym.cli import main; from heli_sym.report import build; "
            "orig = build.build_report; "
            "build.build_report = lambda *a, **k: orig(*a, **{**k, 'sections': ['provenance']}); "
            f"sys.exit(main(['report', '--quick', '--quiet', '--out', {str(out)!r}]))")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env,
                          timeout=300)


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()} if folder.exists() else {}


def fill(mnt: Path) -> None:
    fd = os.open(mnt / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        for size in (1 << 16, 1 << 10, 1):  # large blocks, then the last bytes
            while True:
                try:
                    os.write(fd, b"\0" * size)
                except OSError:
                    break
    finally:
        os.close(fd)


subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(MNT)], check=True)
cases = {
    "simulate": lambda out, d: run("simulate", "--scenario", "hover", "--backend", "casadi", "--duration", d,
                                   "--quiet", "--out", str(out)),  # quiet: the error is the one line
    "montecarlo": lambda out, d: run("montecarlo", "--controller", "csmc", "--scenario", "hover", "--runs", "2",
                                     "--workers", "1", "--duration", d, "--backend", "casadi", "--quiet", "--out", str(out)),
    "report": lambda out, d: report(out),
}
which = sys.argv[2:] or list(cases)
outs = {name: MNT / name for name in which}
result = {}
for name in which:
    first = cases[name](outs[name], "0.2")
    result[name] = {"first_rc": first.returncode, "first_err": first.stderr[-2000:], "before": snapshot(outs[name])}
fill(MNT)
for name in which:
    second = cases[name](outs[name], "0.3")
    result[name].update(rc=second.returncode, stderr=second.stderr, after=snapshot(outs[name]))
result["stray"] = sorted(str(p.relative_to(MNT)) for p in MNT.rglob("*")
                         if p.name.startswith(".") or ".tmp" in p.name or "staging" in p.name
                         or "building" in p.name)
print(json.dumps(result))
