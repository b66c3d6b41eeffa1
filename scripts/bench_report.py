"""Wall time of ``heli-sym report``: with an empty cache (cold), then repeated (warm), then ``--no-cache``.

The report runs as a user runs it (``python -m heli_sym report`` in a child process),
three times against one cache folder (``HELI_SYM_CACHE``):

cold
    an empty cache: every compiled library, generated solver, ``make check`` and
    report section is built.
warm
    the same command again: compiled code and sections come from the cache (the
    cache keys cover every input, so this is the time of an unchanged report).
no-cache
    ``--no-cache``: compiled code cached, every section computed afresh (the time
    after a change to heli-sym's sources, which invalidates every section).

Usage::

    python scripts/bench_report.py [--quick] [--cache DIR] [--json PATH] [--skip-cold]

``--cache DIR`` keeps the cache (default: a temporary folder, removed afterwards);
``--skip-cold`` with an existing ``--cache`` times only warm and no-cache.  Prints one
line per run with the slowest sections, and writes ``{run: {"wall_s", "sections":
{id: s}}}`` as JSON with ``--json``.  Wall times, so they vary with the machine's load;
the README row of ``heli-sym report`` states what this script measured.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_report(cache: Path, out: Path, quick: bool, no_cache: bool) -> dict:
    """One ``python -m heli_sym report`` with ``HELI_SYM_CACHE=cache``: wall time and section times."""
    cmd = [sys.executable, "-m", "heli_sym", "report", "--quiet", "--out", str(out)]
    cmd += ["--quick"] if quick else []
    cmd += ["--no-cache"] if no_cache else []
    env = dict(os.environ, HELI_SYM_CACHE=str(cache))
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):  # 1: heli-sym failures in the report, still a timed report
        raise SystemExit(f"report exited {proc.returncode}: {(proc.stderr.strip().splitlines() or [''])[-1]}")
    timings = json.loads((out / "verification.json").read_text(encoding="utf-8"))["provenance"]["timings"]
    sections = {k.split(".")[1]: round(v, 2) for k, v in timings.items()
                if k.startswith("section.") and k.endswith(".wall_s")}
    return {"wall_s": round(wall, 2), "sections": sections, "exit_code": proc.returncode}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="time the quick report")
    p.add_argument("--cache", help="cache folder to use and keep (default: a temporary one)")
    p.add_argument("--skip-cold", action="store_true", help="do not time the cold run (an existing --cache)")
    p.add_argument("--json", help="write the times as JSON to this file")
    args = p.parse_args(argv)
    if args.skip_cold and not args.cache:
        p.error("--skip-cold needs --cache (a cache filled by an earlier report)")
    with tempfile.TemporaryDirectory(prefix="heli-sym-bench-report-") as tmp:
        cache = Path(args.cache) if args.cache else Path(tmp) / "cache"
        runs = [] if args.skip_cold else [("cold", False)]
        runs += [("warm", False), ("no-cache", True)]
        out: dict = {"quick": args.quick, "cpus": os.cpu_count(), "load_avg_1min_before": os.getloadavg()[0]}
        for name, no_cache in runs:
            res = run_report(cache, Path(tmp) / f"report-{name}", args.quick, no_cache)
            out[name] = res
            slow = sorted(res["sections"].items(), key=lambda kv: -kv[1])[:4]
            print(f"{name:9s} {res['wall_s']:7.1f} s   slowest: " + ", ".join(f"{k} {v:.1f} s" for k, v in slow),
                  flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
