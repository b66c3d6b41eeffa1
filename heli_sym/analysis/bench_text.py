"""The text and the JSON document of a benchmark run (``heli-sym bench``).

Computing apart from presenting: :mod:`heli_sym.analysis.bench` measures and
returns a dict; :func:`format_report` turns it into the printed table (numbers,
ratios, PASS/MISS, folded at :data:`WIDTH`) and :func:`bench_document` into the
``bench --json`` document.  A stage that was not run (``bench --only``) shows as
"not measured" and its targets as ``n/a``.
"""

from __future__ import annotations

import textwrap
from typing import Any


from heli_sym.analysis.bench import STAGE_NAMES, ratio
from heli_sym.jsontext import jsonable

__all__ = ["format_report", "bench_document", "missed_targets", "WIDTH", "NOT_RUN"]


def _ratios(res: dict[str, Any]) -> dict[str, Any]:
    """Every ratio :func:`format_report` prints, computed once (None when not measured)."""
    cl, st = res["closed_loop"], res["step"]
    k = cl.get("c_kernel_s")
    return {
        "closed_loop": {"vm_over_c": ratio(cl.get("casadi_s"), cl.get("c_s")),
                        "numpy_over_c": ratio(cl.get("numpy_s"), cl.get("c_s")),
                        "vm_over_c_kernel": ratio(cl.get("casadi_s"), k),
                        "numpy_over_c_kernel": ratio(cl.get("numpy_s"), k),
                        "c_share_outside_compiled_code": (1 - k / cl["c_s"]) if k and cl.get("c_s") else None,
                        "numpy_over_c_cpu": ratio(cl.get("numpy_cpu_s"), cl.get("c_cpu_s"))},
        "step": {"vm_over_c_mapped": ratio(st.get("casadi_mapped_us"), st.get("c_mapped_us"))},
    }


def missed_targets(res: dict[str, Any]) -> list[str]:
    """Keys of the targets of a :func:`run_benchmarks` result that were measured and missed.

    Parameters
    ----------
    res : dict
        From :func:`run_benchmarks`.

    Returns
    -------
    list of str
    """
    return [t["key"] for t in res["targets"] if t["verdict"] == "MISS"]


def bench_document(res: dict[str, Any]) -> dict[str, Any]:
    """Every figure :func:`format_report` prints, as JSON-ready data (``bench --json``).

    Parameters
    ----------
    res : dict
        From :func:`run_benchmarks`.

    Returns
    -------
    dict
        ``environment``, ``quick``; ``closed_loop`` (seconds per 60 s flight: ``c``, ``vm``,
        ``numpy`` and ``c_kernel`` entries, ``ratios``, the agreement checks); ``step``
        (microseconds per step: ``c``, ``vm``, ``ratios``); ``loading`` (seconds); ``nmpc``
        (``{mode: {"N", "n", "c": {"closed_loop": {"median_ms", "p95_ms", ...}, "cold_start": ...},
        "vm": {...}, "vm_over_c_median", "max_abs_diff"}}``); ``campaign`` (runs/s per worker count,
        speed-up); ``targets`` (value, target, verdict) and ``missed`` (keys of missed targets).
    """
    cl, st, mp = res["closed_loop"], res["step"], dict(res.get("mpc") or {})
    ratios = _ratios(res)
    closed = {
        "scenario": cl.get("scenario"), "controller": cl.get("controller"), "disturbance": cl.get("disturbance"),
        "duration_s": cl.get("duration_s"),
        "c": {"s": cl.get("c_s"), "runs_s": cl.get("c_runs_s"), "cpu_s": cl.get("c_cpu_s"),
              "metrics_cpu_ms": cl.get("c_metrics_cpu_ms")},
        "vm": {"s": cl.get("casadi_s"), "runs_s": cl.get("casadi_runs_s"), "cpu_s": cl.get("casadi_cpu_s")},
        "numpy": {"s": cl.get("numpy_s"), "measured_s": cl.get("numpy_measured_s"), "cpu_s": cl.get("numpy_cpu_s"),
                  "measured_duration_s": cl.get("numpy_measured_duration_s"), "scaled_to_duration": True},
        "c_kernel": {"s": cl.get("c_kernel_s"), "step_us": cl.get("c_kernel_step_us")},
        "numpy_agreement": cl.get("numpy_agreement"), "c_vs_vm_max_abs": cl.get("c_vs_casadi_max_abs"),
        "ratios": ratios["closed_loop"],
    }
    step = {"function": st.get("function"), "n_mapped": st.get("n_mapped"),
            "c": {"mapped_us": st.get("c_mapped_us"), "single_call_us": st.get("c_single_call_us")},
            "vm": {"mapped_us": st.get("casadi_mapped_us"), "single_call_us": st.get("casadi_single_call_us")},
            "ratios": ratios["step"]}
    mode = mp.pop("mode", "not measured")
    nmpc = {mode: {"N": mp.pop("N", None), "n": mp.pop("n", None), "c": mp.pop("c", None), "vm": mp.pop("vm", None),
                   "vm_over_c_median": mp.pop("speedup_median", None), **mp}}
    campaign = {k: v for k, v in (res.get("campaign") or {}).items() if k != "formatted"}
    return jsonable({"quick": res["quick"], "environment": res["environment"],
                      "stages": list(res.get("stages", STAGE_NAMES)), "closed_loop": closed, "step": step,
                      "loading": res["loading"], "nmpc": nmpc, "campaign": campaign, "targets": res["targets"],
                      "missed": missed_targets(res)})


def _fmt(v: Any, unit: str = "", digits: int = 3) -> str:
    if not isinstance(v, (int, float)):
        return str(v)
    return f"{v:.{digits}g}{unit}"


def _target_value(v: Any, target: float, unit: str = "") -> str:
    """``v`` for its target's row: with more digits when three would show the target itself.

    1.7992 printed as "1.8x" beside "target >= 1.8x   MISS" reads as a pass.
    """
    if not isinstance(v, (int, float)):
        return "n/a"  # a stage not run, or no compiler
    shown = _fmt(v, unit)
    if v != target and shown == _fmt(target, unit):
        shown = _fmt(v, unit, 6)
    return shown


def _format_mpc(mp: dict[str, Any] | None) -> list[str]:
    """Report lines of the NMPC measurement (:func:`heli_sym.analysis.bench._mpc`)."""
    if not mp:
        return [f"NMPC solve per step: {NOT_RUN}"]
    if "vm" not in mp:
        return [f"NMPC solve per step: {mp.get('note', 'not measured')}"]
    lines = [f"NMPC solve per step ({mp['mode']}, N = {mp['N']}, {mp['n']} steps): median / p95 of one solver "
             "call from Python (argument conversion included)"]
    for key, what in (("closed_loop", "closed loop, maneuver, warm start"), ("cold_start", "cold start, hover")):
        row = []
        for b, label in (("c", "C"), ("vm", "CasADi VM")):
            m = (mp.get(b) or {}).get(key)
            if m:
                row.append(f"{label} {_fmt(m['median_ms'], ' ms')} / {_fmt(m['p95_ms'], ' ms')}")
        ratio = mp.get("speedup_median", {}).get(key)
        extra = ("" if not ratio else f"   C is {ratio:.3g}x faster than the VM (median)" if ratio >= 1
                 else f"   the VM is {1 / ratio:.3g}x faster than C (median)")
        lines.append(f"  {what:<36} {'   '.join(row)}{extra}")
    if "max_abs_diff" in mp:
        lines.append(f"  C vs VM cold-start solutions: max |diff| = {mp['max_abs_diff']:.1e}")
    for kind, e in (mp.get("rti_solvers") or {}).items():
        cells = [f"{lab} {_fmt(e[b]['median_ms'], ' ms')}" for b, lab in (("c", "C"), ("vm", "VM")) if e.get(b)]
        comp = e.get("compile")
        du = max((v for v in e["max_abs_du_vs_sqpmethod"].values() if v is not None), default=None)
        lines.append(f"  RTI step {kind:<14} {'   '.join(cells)}"
                     + (f"   C/VM {e['c_over_vm']:.2f}" if e.get("c_over_vm") else "")
                     + (f"   compile {comp['cpu_s']:.1f} s CPU" if comp else "")
                     + (f"   max |u - u_sqpmethod| {du:.1e}" if du is not None else ""))
    if "note" in mp:
        lines.append(f"  {mp['note']}")
    return lines


#: The line of a stage that was not run (``bench --only``).
NOT_RUN = "not measured (not among the stages run: heli-sym bench --only)"


def _format_closed_loop(cl: dict[str, Any]) -> list[str]:
    """Report lines of the closed-loop measurement (:func:`heli_sym.analysis.bench._closed_loop`)."""
    if not cl:
        return [f"closed loop: {NOT_RUN}"]
    lines = [f"closed loop: {cl['duration_s']:g} s {cl['scenario']}, {cl['controller']}, {cl['disturbance']} "
             "disturbance, h = 1 ms (the whole simulate() call after warm-up, best of the runs)"]
    c_s = cl.get("c_s")
    rows = [("C backend", c_s), ("CasADi VM", cl.get("casadi_s"))]
    if "numpy_s" in cl:
        rows.append((f"numpy loop (best {_fmt(cl['numpy_measured_s'], ' s')} on "
                     f"{cl['numpy_measured_duration_s']:g} s, scaled)", cl["numpy_s"]))
    for label, v in rows:
        versus = ""
        if c_s and v and label != "C backend":
            versus = (f"   the C backend is {v / c_s:.3g}x faster than this" if v >= c_s
                     else f"   this is {c_s / v:.3g}x faster than the C backend")
        lines.append(f"  {label:<50} {_fmt(v, ' s'):>9}{versus}")
    if "c_kernel_s" in cl:
        k = cl["c_kernel_s"]
        extra = f", {cl['numpy_s'] / k:.3g}x faster than numpy" if "numpy_s" in cl else ""
        lines.append(f"  {'compiled chunk alone (pre-tiled inputs, no Python)':<50} {_fmt(k, ' s'):>9}   "
                     f"{cl['casadi_s'] / k:.3g}x faster than the VM{extra}")
        if c_s:
            lines.append(f"  (simulate() with the C backend spends {100 * (1 - k / c_s):.0f}% of its time outside "
                         "the compiled code: loading the gains and the scenario, the disturbance realisation and its "
                         "wind table, first touch of the result arrays, the result's log copy and its metrics)")
    if cl.get("numpy_cpu_s") and cl.get("c_cpu_s"):
        lines.append(f"  CPU time (whole simulate() call, numpy scaled): C {_fmt(cl['c_cpu_s'], ' s')}, numpy "
                     f"{_fmt(cl['numpy_cpu_s'], ' s')}: {cl['numpy_cpu_s'] / cl['c_cpu_s']:.3g}x (wall ratios "
                     "on a busy machine measure the scheduler too)")
    if "c_kernel_step_us" in cl:
        lines.append(f"  (C kernel: {_fmt(cl['c_kernel_step_us'], ' us')} per closed-loop step incl. plant, "
                     "reference and disturbance)")
    if "c_metrics_cpu_ms" in cl:
        lines.append(f"  (metrics of a 60 s run: {_fmt(cl['c_metrics_cpu_ms'], ' ms')} CPU; the run's checks are in the "
                     "compiled step, scanned only when a sample fails)")
    if "numpy_agreement" in cl:
        a = cl["numpy_agreement"]
        lines.append(f"  numpy loop vs CasADi simulation on {a['duration_s']:g} s: max rel. diff x {a['x']:.1e}, "
                     f"u {a['u']:.1e}, memory {a['memory']:.1e} (same closed loop)")
    elif "numpy" in cl:
        lines.append(f"  numpy loop: {cl['numpy']}")
    if "c_vs_casadi_max_abs" in cl:
        lines.append(f"  C vs VM final state: max |diff| = {cl['c_vs_casadi_max_abs']:.1e}")
    return lines


def _format_step(st: dict[str, Any]) -> list[str]:
    """Report lines of the controller-step measurement (:func:`heli_sym.analysis.bench._step`)."""
    if not st:
        return [f"controller step: {NOT_RUN}"]
    lines = [f"controller step {st['function']}: mapped call over {st['n_mapped']} inputs / {st['n_mapped']}, "
             "and one call from Python"]
    for b, label in (("c", "C"), ("casadi", "CasADi VM")):
        if f"{b}_mapped_us" in st:
            lines.append(f"  {label:<10} mapped {_fmt(st[f'{b}_mapped_us'], ' us'):>10} per step    single call "
                         f"{_fmt(st[f'{b}_single_call_us'], ' us'):>9}")
    if "c_mapped_us" in st:
        r = st["casadi_mapped_us"] / st["c_mapped_us"]
        lines.append((f"  C is {r:.3g}x faster than the VM" if r >= 1 else f"  the VM is {1 / r:.3g}x faster than C")
                     + " per step (mapped); a single call is dominated by the Python call overhead")
    return lines


def _format_loading(ld: dict[str, Any]) -> list[str]:
    """Report lines of the loading measurement (:func:`heli_sym.analysis.bench._loading`)."""
    if not ld:
        return [f"loading: {NOT_RUN}"]
    lines = ["loading (temporary HELI_SYM_CACHE)"]
    if "cold_loop_s" in ld:
        lines.append(f"  cold compile + load, closed-loop chunk  {_fmt(ld['cold_loop_s'], ' s'):>9}")
        lines.append(f"  cold compile + load, controller step    {_fmt(ld['cold_step_s'], ' s'):>9}")
        if "warm_loop_s" in ld:
            hit = "" if ld.get("warm_cache_hit") else "  (cache MISS in the fresh process!)"
            lines.append(f"  warm load (cached), fresh process       {_fmt(ld['warm_loop_s'], ' s'):>9}{hit}")
        else:
            lines.append(f"  warm load: failed ({ld.get('warm_loop_error')})")
        lines.append(f"  warm load (cached), same process        {_fmt(ld['warm_loop_in_process_s'], ' s'):>9}")
    else:
        lines.append(f"  {ld.get('note', 'not measured')}")
    return lines


def format_report(res: dict[str, Any]) -> str:
    """Human-readable report of :func:`~heli_sym.analysis.bench.run_benchmarks` (numbers, ratios, PASS/MISS).

    Parameters
    ----------
    res : dict
        From :func:`~heli_sym.analysis.bench.run_benchmarks`.

    Returns
    -------
    str
        Lines of at most :data:`WIDTH` characters.
    """
    env = res["environment"]
    stages = res.get("stages", STAGE_NAMES)
    lines = [f"heli-sym bench{' (quick)' if res['quick'] else ''}: python {env['python']}, casadi {env['casadi']}, "
             f"numpy {env['numpy']}, {env['machine']}, compiler {env['compiler']} ({env['cflags']})"
             + ("" if tuple(stages) == STAGE_NAMES else f"; stages run: {', '.join(stages)}"), ""]
    lines += _format_closed_loop(res["closed_loop"]) + [""] + _format_step(res["step"]) + [""]
    lines += _format_loading(res["loading"]) + [""] + _format_mpc(res.get("mpc"))
    camp = res.get("campaign") or {}
    if "formatted" in camp:
        lines += ["", camp["formatted"]]
    else:
        lines += ["", f"campaign throughput: {camp.get('note', NOT_RUN)}"]
    missed = missed_targets(res)
    lines += ["", "targets" + (f" ({len(missed)} missed: a measurement, not a failed check; "
                               "'heli-sym bench --strict' exits 1 on a miss)" if missed else "")]
    for t in res["targets"]:
        v = t["value"]
        unit = "x" if t["key"].startswith("loop") or t["key"].endswith("speedup") else ""
        shown = _target_value(v, t["target"], unit)
        lines.append(f"  {t['what']:<42} {shown:>9}   target {t['op']} {t['target']:g}{unit}   "
                     f"{t['verdict']}")
    return "\n".join(_wrapped(line) for line in "\n".join(lines).split("\n"))


#: Width of the printed report (terminals, the report's text block); longer lines are wrapped.
WIDTH = 120


def _wrapped(line: str) -> str:
    """``line`` folded at :data:`WIDTH` between words, continuations indented 4 beyond its own indent."""
    if len(line) <= WIDTH:
        return line
    indent = " " * (len(line) - len(line.lstrip()) + 4)
    return "\n".join(textwrap.wrap(line, WIDTH, subsequent_indent=indent, break_long_words=False,
                                    break_on_hyphens=False))
