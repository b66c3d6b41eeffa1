"""Code-generation section: compiled C vs CasADi VM, the C99 export, single precision and the MCU build, benchmarks."""

from __future__ import annotations

import tempfile
import time
from typing import Any

from heli_sym.conventions import H
from heli_sym.report.constants import PAPER_CONTROLLERS
from heli_sym.report.context import Context, error_message
from heli_sym.report.jsonable import jsonable
from heli_sym.report.markup import esc, num, render_generic, status_badge, table
from heli_sym.verify.equivalence import (EQUIV_SAMPLES, check_exports, closed_loop_equivalence, codegen_export,
                                        compiler_missing, export_for_check, float_closed_loop, mcu_build)

__all__ = ["section_codegen", "prefetch_codegen"]


def prefetch_codegen(ctx: Context) -> bool:
    """Queue the export's ``make check`` and ``make mcu`` in the background unless the section is cached.

    Both wait on the C compiler (other processes), so on a machine with two cores they
    overlap the simulations run before this section; the section then takes their results
    (:meth:`Context.memo` of the same keys).  The exported files are written here, in
    the calling thread (Python and CasADi work a background thread would wait for behind
    the main thread), into a scratch folder the background job removes when done.

    Parameters
    ----------
    ctx : Context

    Returns
    -------
    bool
        Whether anything was started (False: the section's checks come from the cache).
    """
    if ctx.is_cached("codegen"):
        return False
    scratch = tempfile.TemporaryDirectory(prefix="heli-sym-codegen-")
    try:
        exported = export_for_check(scratch.name, include_mpc=not ctx.quick)
    except Exception:  # noqa: BLE001 - the section exports again and reports the error
        scratch.cleanup()
        return False

    def check() -> dict[str, Any]:
        try:
            return check_exports(exported)
        finally:
            scratch.cleanup()

    ctx.prefetch("codegen-export", check)
    ctx.prefetch("mcu-build", mcu_build)
    return True


def _equivalence(ctx: Context) -> dict[str, Any]:
    """Compiled C vs CasADi VM at states of the report's maneuver runs (no compiler: not available)."""
    reason = compiler_missing()
    if reason:
        return {"available": False, "reason": reason}
    _, runs = ctx.comparison("maneuver")
    return closed_loop_equivalence(runs, seed=ctx.seed, duration=ctx.durations["maneuver"],
                                   controllers=PAPER_CONTROLLERS, scenario="maneuver", gains="default")


def _single_precision(ctx: Context, data: dict[str, Any], errors: list[str]) -> list[str]:
    """The float32 controller in closed loop against the double one, and the Cortex-M4F build (``make mcu``)."""
    parts = ['<h3 id="float32">Single precision: float32 controller, double plant</h3>']
    try:
        fl = ctx.memo("float-closed-loop", lambda: float_closed_loop(ctx.durations["maneuver"]))
    except Exception as exc:  # noqa: BLE001
        errors.append(f"float32 closed loop: {error_message(exc)}")
        fl = {"available": True, "status": "fail", "detail": error_message(exc)}
    data["float_closed_loop"] = fl
    if not fl.get("available"):
        parts.append(f"<p>Not checked: {esc(fl.get('reason'))}.</p>")
    elif "rms_error" not in fl:
        parts.append(f'<p class="err">{esc(fl["detail"])}</p>')
    else:
        parts.append("<p>The single-precision export (<code>heli-sym codegen --real float</code>: "
                     "<code>casadi_real</code> = float, <code>f</code> literals, <code>sinf</code>/<code>powf</code>, "
                     "built with <code>-Wdouble-promotion -Wfloat-conversion -Werror</code>) called through ctypes, "
                     "flying the maneuver reference through the exported double RK4 plant beside the double "
                     f"controller (CasADi VM), {esc(num(fl['duration']))} s without disturbance "
                     "(<code>heli_sym.verify.equivalence.float_closed_loop</code>).</p>")
        parts.append(table(["", "RMS position error [m]", "RMS difference to double [m]", "share of the double error",
                            "max |u_float - u_double| [rad]", "status"],
                           [["double controller", esc(num(fl["rms_error"]["double"], 5)), "-", "-", "-", ""],
                            ["float32 controller", esc(num(fl["rms_error"]["float"], 5)),
                             esc(num(fl["rms_difference"], 3)), esc(f"{100 * fl['relative_difference']:.3g} %"),
                             esc(num(fl["max_input_difference"], 3)), status_badge(fl["status"])]],
                           cls="numbers"))
        parts.append(f"<p>Target: the difference at most {100 * fl['tol']:g} % of the RMS error.</p>")
    parts.append('<h3 id="mcu">Cortex-M4F build (<code>make mcu</code>)</h3>')
    try:
        mcu = ctx.memo("mcu-build", mcu_build)
    except Exception as exc:  # noqa: BLE001
        errors.append(f"make mcu: {error_message(exc)}")
        mcu = {"available": True, "status": "fail", "detail": error_message(exc)}
    data["mcu"] = mcu
    if not mcu.get("available"):
        parts.append(f"<p>Not built here: {esc(mcu['reason'])} (then <code>make mcu</code> in "
                     "<code>codegen/csmc_float/</code>).</p>")
    elif mcu.get("flash_bytes") is None:
        parts.append(f'<p class="err">{esc(mcu["detail"])}</p>')
    else:
        parts.append("<p>The float CSMC export cross-compiled with <code>arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb "
                     "-mfpu=fpv4-sp-d16 -mfloat-abi=hard</code>, linked with newlib; the step time is counted from the "
                     "disassembly with the cycles-per-instruction table of <code>mcu_report.sh</code> (an estimate, "
                     "not a measurement).</p>")
        kib = lambda b: f"{b} B ({b / 1024:.1f} KiB)"  # noqa: E731
        parts.append(table(["figure", "value", "target"], [
            ["flash (text + data, linked)", esc(kib(mcu["flash_bytes"])), esc(f"<= {kib(mcu['flash_limit'])}")],
            ["flash of the library object alone", esc(kib(mcu["library_flash_bytes"])), ""],
            ["static RAM (data + bss, linked)", esc(f"{mcu['static_ram_bytes']} B"), ""],
            ["largest stack frame", esc(f"{mcu['largest_frame_bytes']} B"), ""],
            ["sum of the library's stack frames", esc(f"{mcu['frames_sum_bytes']} B"),
             esc(f"<= {mcu['stack_limit']} B")],
            ["step time estimate", esc(f"{mcu['step_cycles']} cycles = {num(mcu['step_us'])} us at {mcu['mhz']} MHz"),
             esc(f"< {num(1e6 * H)} us (the sample time)")],
            ["status", status_badge(mcu["status"]), ""]], cls="numbers"))
    return parts


def section_codegen(ctx: Context) -> dict[str, Any]:
    """Code generation: compiled C vs CasADi VM, the C99 export, float32 closed loop and MCU build, benchmarks.

    All but the benchmarks is cached on disk (:meth:`Context.persist`); the benchmarks are
    wall-clock measurements of this machine, taken afresh on every report.

    Parameters
    ----------
    ctx : Context
        The build context.

    Returns
    -------
    dict
        ``{"html", "data", "errors"}``.
    """
    core, hit = ctx.persist("codegen", lambda: _codegen_core(ctx))
    data = dict(core["data"])
    errors = list(core["errors"])
    parts = [core["html"], *_benchmarks(ctx, data, errors)]
    if hit and (ctx.quick or ctx.timings.get("bench.cached")):
        ctx.timings["section.codegen.cached"] = True
    return {"html": "\n".join(parts), "data": data, "errors": errors}


def _codegen_core(ctx: Context) -> dict[str, Any]:
    """Everything of the section but the benchmarks (deterministic: cached)."""
    errors: list[str] = []
    parts = []
    data: dict[str, Any] = {}
    try:
        eq = _equivalence(ctx)
    except Exception as exc:  # noqa: BLE001
        errors.append(f"equivalence: {error_message(exc)}")
        eq = {"available": False, "reason": error_message(exc)}
    data["equivalence"] = eq
    parts.append('<h3 id="equivalence">Compiled C vs CasADi virtual machine</h3>')
    if eq.get("available"):
        parts.append(f"<p>The closed-loop step (controller, observers, allocation, RK4 plant, disturbance) is "
                     f"generated as C by CasADi, compiled, and evaluated beside the CasADi VM at up to "
                     f"{EQUIV_SAMPLES} loop states recorded along the maneuver; relative difference "
                     f"|a - b| / (1 + |a|).</p>")
        parts.append(table(["controller", "status", "detail"],
                            [[esc(n), status_badge(v["status"]), esc(v["detail"])] for n, v in eq["controllers"].items()]))
    else:
        parts.append(f"<p>Not checked: {esc(eq.get('reason'))}.</p>")
    parts.append('<h3 id="export">Standalone C99 export</h3>')
    try:
        exp = ctx.memo("codegen-export", lambda: codegen_export(include_mpc=not ctx.quick))
        data["export"] = exp
        parts.append("<p><code>heli_sym.codegen.export.export</code> of every controller into a scratch folder, built "
                     "with <code>-std=c99 -Wall -Wextra -Werror -pedantic</code> and its C test run (reference "
                     "values from the CasADi VM).</p>")
        parts.append(table(["controller", "C test", "detail", "files"],
                            [[esc(n), status_badge(e["c_test"]["status"]), esc(e["c_test"]["detail"]),
                              esc(", ".join(f"{f} ({v['bytes']} B)" for f, v in e["files"].items()))]
                             for n, e in exp.items()]))
    except Exception as exc:  # noqa: BLE001
        errors.append(f"C99 export: {error_message(exc)}")
        data["export"] = {"error": error_message(exc)}
        parts.append(f'<p class="err">{esc(error_message(exc))}</p>')
    parts += _single_precision(ctx, data, errors)
    return {"html": "\n".join(parts), "data": data, "errors": errors}


def _benchmarks(ctx: Context, data: dict[str, Any], errors: list[str]) -> list[str]:
    """The benchmark block (skipped under ``quick``): its HTML parts; fills ``data`` and ``errors``.

    The measurement is cached like the sections (the key covers this machine, see
    :func:`heli_sym.report.cache.inputs_fingerprint`) and states when it was taken;
    ``heli-sym report --no-cache`` or ``heli-sym bench`` measures again.
    """
    parts = ['<h3 id="benchmarks">Benchmarks</h3>']
    if ctx.quick:
        data["benchmarks"] = {"skipped": "quick mode"}
        parts.append("<p>Skipped in quick mode (run <code>heli-sym report</code> or <code>heli-sym bench</code>).</p>")
        return parts
    res, hit = ctx.persist("benchmarks", _measure)
    data["benchmarks"] = res["data"]
    errors += res["errors"]
    ctx.timings.update(res["timings"])
    if hit:
        ctx.timings["bench.cached"] = True
    return parts + [res["html"]]


def _targets_table(targets: list[dict[str, Any]]) -> str:
    """The benchmark's speed targets, one row each: measured value, target, met or missed."""
    if not targets:
        return ""
    shown = {"PASS": status_badge("pass") + " met", "MISS": status_badge("warn") + " missed"}
    rows = [[esc(t["what"]), esc(num(t.get("value"), 3)), esc(f"{t['op']} {num(t['target'])}"),
             shown.get(t["verdict"], esc(str(t["verdict"])))] for t in targets]
    return table(["figure", "measured", "target", ""], rows, cls="numbers")


def _measure() -> dict[str, Any]:
    """``run_benchmarks(quick=True)``: its HTML, data, errors and wall-clock timings."""
    from datetime import datetime, timezone

    try:
        from heli_sym.analysis.bench import run_benchmarks
        from heli_sym.analysis.bench_text import format_report

        t0 = time.perf_counter()
        res = run_benchmarks(quick=True)
        when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        timings = {"bench.wall_s": time.perf_counter() - t0, "bench.result": jsonable(res), "bench.measured_utc": when}
        try:
            text = format_report(res)
        except Exception:  # noqa: BLE001 - fall back to the generic rendering
            text = ""
        html = (f"<p>Measured on this machine on {esc(when)} "
                "(<code>heli_sym.analysis.bench.run_benchmarks(quick=True)</code>; kept with the cached sections "
                "until an input changes: <code>heli-sym report --no-cache</code> or <code>heli-sym bench</code> "
                "measures again); wall-clock numbers vary between runs and are kept in the provenance block. "
                "A missed target is a measurement, not a failed check.</p>"
                + _targets_table(res.get("targets") or [])
                + (f"<details><summary>every figure measured (the text of <code>heli-sym bench</code>)</summary>"
                   f"<pre>{esc(text)}</pre></details>" if text else render_generic(res)))
        return {"html": html, "data": {"ran": True, "quick": True, "result": "in provenance.timings (wall-clock)"},
                "errors": [], "timings": timings}
    except Exception as exc:  # noqa: BLE001
        return {"html": f'<p class="err">{esc(error_message(exc))}</p>', "data": {"error": error_message(exc)},
                "errors": [f"benchmarks: {error_message(exc)}"], "timings": {}}
