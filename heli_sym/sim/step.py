"""One closed-loop step as a CasADi Function, and its chunks (``mapaccum``).

One closed-loop *step* is a single CasADi Function of the loop state
``S = [x (12), controller memory, k]``, the gain vector, Delta (72, row-major)
and the step's wind input (6: ``[f_dw, tau_dw]`` at the RK4 stage times
``t_k``, ``t_k + h/2``, ``t_k + h``, from the table precomputed before the loop;
:mod:`heli_sym.sim.disturbance_inputs`):

1. t = k h; the reference and its derivatives at t (scenario, eq. 51);
2. the controller step (observers, law, allocation) gives u, held constant (ZOH);
3. the plant (1) advances by one classical RK4 step of length h with the
   lumped disturbance [f_d; tau_d] = Delta x + d_wind evaluated at every stage
   (Delta x at the stage state, d_wind the exact stage sample of the table);
4. the true d_1, d_2, d_3 (derived channels) and the estimates are logged.

A step is built with the disturbance parts a realisation has
(:attr:`heli_sym.sim.disturbance.Disturbance.terms`); without them it has no
disturbance code and ignores its Delta and wind inputs.

The step also returns ``ok``: 1 when the sample passes every check of
:func:`heli_sym.sim.loop.check_chunk` (guards of :data:`GUARD_MIN`, bounds of
:data:`BOUNDS`, every entry finite) and the reference with every derivative the
law reads (orders 0..4 of P_r, 0..2 of psi_r) is finite, else 0.  The step is advanced ``chunk``
times by ``mapaccum`` and the chunk function (:func:`chunk_of`) returns the number
of failing samples with the states and logs, so the loop looks at one number per
chunk and scans the chunk only when it is not 0.  The chunk function runs in
CasADi's virtual machine (:func:`chunk_of`: ``mapaccum``) or compiled to C
(:func:`chunk_source`: the generated step inside a plain C loop that writes every
state straight into its output column and reads the next step's state from there,
so there are none of the per-step copies of ``mapaccum``'s generated code; 30 %
less time per step, bitwise the same numbers).  Gains and Delta are one column
for the whole chunk in both.  On x86-64 Linux the compiled step's body is built twice,
for AVX2 and for any x86-64, and the loader picks the one the processor runs
(:func:`clone_for_avx2`: about 10 % less time per step, the same numbers bit for bit),
so a library shipped to another host of a campaign runs there too.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

import casadi as ca
import jinja2

from heli_sym import disk_cache, jit
from heli_sym.c_runtime import rewrite_runtime
from heli_sym.control.base import N_DHAT, Controller
from heli_sym.conventions import H
from heli_sym.model.plant import NX, plant_rhs, thrust
from heli_sym.sim.disturbance_inputs import N_DELTA, N_WIND, TERMS, lumped_from_inputs
from heli_sym.sim.hoist import split_constant
from heli_sym.sim.scenario import BOUNDS, GUARD_MIN, Scenario  # a flight's bounds: its initial state's too

__all__ = ["CHUNK", "LOG_FIELDS", "LOG_SLICES", "N_LOG", "BOUNDS", "GUARD_MIN", "FINITE_MAX", "plant_step",
           "closed_loop_step", "chunk_of", "chunk_source", "chunk_function", "chunk_artefact", "load_chunk_artefact", "scenario_key",
           "CHUNK_MEMO", "ARTEFACTS", "clone_for_avx2"]

CHUNK = 1000
#: |sum of a sample's outputs| above this counts as non-finite in the step's ``ok`` (NaN fails every comparison).
FINITE_MAX = 1e300

# log layout of one step
LOG_FIELDS = [("u", 4), ("sigma", 4), ("T_m", 1), ("d_true", N_DHAT), ("d_hat", N_DHAT), ("P_r", 3), ("psi_r", 1),
              ("guard", 3)]
LOG_SLICES: dict[str, slice] = {}
_i = 0
for _name, _n in LOG_FIELDS:
    LOG_SLICES[_name] = slice(_i, _i + _n)
    _i += _n
N_LOG = _i

def plant_step(der: Any, params: Any, x: Any, u: Any, delta: Any, wind: Any, terms: tuple[str, ...] = TERMS,
               h: float = H) -> tuple[Any, Any]:
    """One classical RK4 step of the plant (1) with u held and the true disturbance channels.

    Parameters
    ----------
    der : DerivedTerms
        The derived channels d_1, d_2, d_3 (:func:`heli_sym.model.derivation.derive_terms`).
    params : HelicopterParams
        The plant.
    x, u : casadi.SX
        State (12) and held input (4).
    delta : casadi.SX
        Delta, 72 entries row-major.
    wind : casadi.SX
        The step's wind input (6): ``[f_dw, tau_dw]`` at ``t_k``, ``t_k + h/2``, ``t_k + h``.
    terms : tuple of str, default TERMS
        Disturbance parts included (:func:`heli_sym.sim.disturbance_inputs.lumped_from_inputs`).
    h : float
        Step length [s].

    Returns
    -------
    tuple
        ``(x_next, d_true)`` with ``d_true = [d_1; d_2; d_3]`` at the start of the step
        (derived channels of ``der``, actual thrust).
    """

    def f(xs: Any, w: Any) -> Any:
        f_d, tau_d = lumped_from_inputs(xs, delta, w, terms)
        return plant_rhs(params, xs, u, f_d, tau_d)

    w0, w_half, w1 = wind[0:2], wind[2:4], wind[4:6]
    k1 = f(x, w0)
    k2 = f(x + h / 2 * k1, w_half)
    k3 = f(x + h / 2 * k2, w_half)
    k4 = f(x + h * k3, w1)
    x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    f_d, tau_d = lumped_from_inputs(x, delta, w0, terms)
    T_true = thrust(params, x[5], u[0])
    Theta, Omega = x[6:9], x[9:12]
    d_true = ca.vertcat(der.d1(Theta, Omega, T_true, f_d, tau_d), der.d2(Theta, Omega, T_true, f_d, tau_d),
                        der.d3(Theta, Omega, T_true, f_d, tau_d))
    return x_next, d_true


def closed_loop_step(controller: Controller, scenario: Scenario, terms: tuple[str, ...] = TERMS,
                     h: float = H) -> ca.Function:
    """``step(S, gains, delta, wind) -> (S_next, log)``; see module docstring.

    Parameters
    ----------
    controller : Controller
        The controller flown.
    scenario : Scenario
        Supplies the reference.
    terms : tuple of str, default TERMS
        Disturbance parts built in (``dist.terms``; ``()`` for no disturbance code).
    h : float
        Step length [s].

    Returns
    -------
    casadi.Function
    """
    params = controller.params
    nm = controller.n_memory
    S = ca.SX.sym("S", NX + nm + 1)
    p = ca.SX.sym("gains", controller.n_gains)
    dl = ca.SX.sym("delta", N_DELTA)
    wd = ca.SX.sym("wind", N_WIND)
    x, mem, k = S[0:NX], S[NX:NX + nm], S[NX + nm]
    t = k * h
    rP, rpsi = scenario.reference.casadi(t)
    s = controller.parts(x, rP, rpsi, mem, p, h)
    u = s.u

    x_next, d_true = plant_step(controller.der, params, x, u, dl, wd, tuple(terms), h)
    guard = ca.vertcat(s.T_m, ca.cos(x[7]), ca.cos(x[6]))
    log = ca.vertcat(u, s.sigma, s.T_m, d_true, s.d_hat, rP[0:3], rpsi[0], guard)
    out = ca.vertcat(x_next, s.memory_next, k + 1, log)
    ok = _sample_ok(out[0:NX], guard, ca.vertcat(out, rP, rpsi))  # the reference check of the whole flight too
    out = ca.cse(ca.vertcat(out, ok))
    n_S = NX + nm + 1
    suffix = "" if tuple(terms) == TERMS else "_" + ("_".join(terms) or "undisturbed")
    return ca.Function(f"loop_{controller.name.replace('-', '_')}{suffix}", [S, p, dl, wd],
                       [out[0:n_S], out[n_S:-1], out[-1]], ["S", "gains", "delta", "wind"], ["S_next", "log", "ok"])


def _sample_ok(x: Any, guard: Any, everything: Any) -> Any:
    """1 when the sample passes the checks of :func:`heli_sym.sim.loop.check_chunk`, else 0 (CasADi)."""
    conds = [ca.fabs(guard[0]) >= GUARD_MIN["T_m"], ca.fabs(guard[1]) >= GUARD_MIN["cos_theta"],
             ca.fabs(guard[2]) >= GUARD_MIN["cos_phi"], ca.fabs(ca.sum1(everything)) <= FINITE_MAX]
    conds += [ca.fabs(x[i]) <= BOUNDS["position"] for i in range(0, 3)]
    conds += [ca.fabs(x[i]) <= BOUNDS["velocity"] for i in range(3, 6)]
    conds += [ca.fabs(x[i]) <= BOUNDS["rate"] for i in range(9, 12)]
    ok = conds[0]
    for c in conds[1:]:
        ok = ca.logic_and(ok, c)
    return ok


def chunk_of(step: ca.Function, chunk: int) -> ca.Function:
    """``step`` advanced ``chunk`` times: ``(S, gains, delta, wind) -> (S_all, log, n_bad)`` (CasADi VM form).

    ``gains`` and ``delta`` are one column used by every step, ``wind`` has one column
    per step; ``S_all`` has one column per step (``mapaccum``), ``log`` one row per step
    and one column per channel (channel-major in memory: a channel of the chunk is one
    contiguous run, which the run's statistics read without transposing); ``n_bad`` is
    the number of samples whose ``ok`` is 0.  :func:`chunk_source` is the same Function
    as C source.

    Parameters
    ----------
    step : casadi.Function
        A :func:`closed_loop_step`.
    chunk : int
        Steps per call.

    Returns
    -------
    casadi.Function
    """
    acc = step.mapaccum(f"{step.name()}_acc{chunk}", chunk)
    args = [ca.MX.sym(step.name_in(i), step.size1_in(i), chunk if i == 3 else 1) for i in range(step.n_in())]
    S_all, log, ok = acc(args[0], ca.repmat(args[1], 1, chunk), ca.repmat(args[2], 1, chunk), args[3])
    return ca.Function(_chunk_name(step, chunk), args, [S_all, log.T, chunk - ca.sum2(ok)],
                       step.name_in(), ["S_all", "log", "n_bad"])


def _chunk_name(step: ca.Function, chunk: int) -> str:
    return f"{step.name()}_x{chunk}"


def chunk_source(step: ca.Function, chunk: int) -> tuple[str, str]:
    """C source of :func:`chunk_of` ``(step, chunk)``: CasADi's code of the step inside a plain C loop.

    The loop (``sim/templates/chunk_loop.c.j2``) calls the generated step once per
    sample with its state pointer on the previous output column and its result pointer
    on the next one, and exports CasADi's external API, so ``casadi.external`` loads it
    like any generated Function (same signature, names and numbers as the VM form).
    The step's operations on gains and Delta alone run once per chunk
    (:func:`heli_sym.sim.hoist.split_constant`: bitwise the same numbers), and CasADi's
    helper functions are made ``static`` so the compiler inlines them.

    Parameters
    ----------
    step : casadi.Function
        A :func:`closed_loop_step`.
    chunk : int
        Steps per call.

    Returns
    -------
    tuple of str
        The Function's name and the complete C source.
    """
    name = _chunk_name(step, chunk)
    pre, core = split_constant(step, (1, 2))  # gains and Delta are the same for every step of a chunk
    env = jinja2.Environment(loader=jinja2.PackageLoader("heli_sym.sim", "templates"),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True, trim_blocks=True)
    loop = env.get_template("chunk_loop.c.j2").render(
        name=name, step=step.name(), pre=pre.name(), core=core.name(), n_q=pre.size1_out(0), n=int(chunk),
        n_s=step.size1_in(0), n_gains=step.size1_in(1), n_delta=step.size1_in(2), n_wind=step.size1_in(3),
        n_log=step.size1_out(1), name_in=step.name_in(), name_out=["S_all", "log", "n_bad"])
    gen = ca.CodeGenerator(f"{step.name()}.c", {"with_header": False, "verbose": False})
    gen.add(pre)
    gen.add(core)
    # CasADi's helpers (casadi_sign, casadi_fabs, ...) are global functions, which a shared library calls
    # through its PLT, one indirect call each; static, the compiler inlines them (same arithmetic)
    src = _HELPER.sub(r"static \1 \2(", rewrite_runtime(gen.dump()))
    return name, clone_for_avx2(src, core.name(), env.get_template("target_clones.c.j2").render()) + loop


_HELPER = re.compile(r"^(casadi_real|casadi_int|void|int) (casadi_[A-Za-z0-9_]+)\(", re.MULTILINE)


def clone_for_avx2(src: str, core: str, clones: str) -> str:
    """``src`` with the body of the Function ``core`` compiled for AVX2 too (``templates/target_clones.c.j2``).

    CasADi's code of a Function ``core`` is a ``static int casadi_fN(...)`` body called by the
    exported ``core(...)``; that body gets the ``HELI_SYM_STEP_CLONES`` attribute, defined by
    ``clones`` just before it (after CasADi's includes, which tell the C library): one clone
    for processors with AVX2, one for any x86-64, picked when the library is loaded.  The
    clones' numbers are the same bit for bit (the closed loop against the VM, tests); the AVX2
    clone takes about 10 % less time per step and the compile about 0.4 s more.

    Parameters
    ----------
    src : str
        Generated C source.
    core : str
        Name of the Function whose body is cloned.
    clones : str
        The C text defining ``HELI_SYM_STEP_CLONES``.

    Returns
    -------
    str
        The source with the attribute; ``src`` unchanged when the body is not found (a CasADi
        that writes its code another way: the plain function, as with any other compiler).
    """
    call = re.search(rf"^CASADI_SYMBOL_EXPORT int {re.escape(core)}\([^)]*\)\s*\{{\s*return (casadi_f\d+)\(",
                     src, re.MULTILINE)
    if call is None:
        return src
    head = f"static int {call.group(1)}("
    at = src.find("\n" + head)
    if at < 0:
        return src
    return src[:at + 1] + clones + "HELI_SYM_STEP_CLONES " + src[at + 1:]


CHUNK_MEMO: dict[tuple[Any, ...], ca.Function] = {}
#: The compiled library of each compiled chunk in CHUNK_MEMO: ``{"name", "file", "sha256"}`` (campaigns ship it).
ARTEFACTS: dict[tuple[Any, ...], dict[str, str]] = {}


def _chunk_key(controller: Controller, scenario: Scenario, terms: Any, chunk: int, backend: str) -> tuple[Any, ...]:
    return (controller.name, controller.params, controller.discretization, scenario_key(scenario), tuple(terms),
            int(chunk), backend)


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _key_digest(key: tuple[Any, ...]) -> str:
    """Digest of a memo key (names what a shipped library computes: controller, plant, scenario, terms, size)."""
    return _sha256(repr(key).encode())


def chunk_function(controller: Controller, scenario: Scenario, terms: tuple[str, ...], chunk: int,
                   backend: str) -> ca.Function:
    """The closed-loop step advanced ``chunk`` times (``mapaccum``), in the given backend.

    Memoised per process on everything that defines it (controller, helicopter
    parameters, scenario, disturbance parts, sizes, backend); compiled code is also
    cached on disk by :mod:`heli_sym.jit`, keyed by the hash of its source.

    Parameters
    ----------
    controller : Controller
        The controller flown.
    scenario : Scenario
        Supplies the reference.
    terms : tuple of str
        Disturbance parts built in (``dist.terms``).
    chunk : int
        Steps per call.
    backend : {"c", "casadi"}
        Compiled or CasADi VM.

    Returns
    -------
    casadi.Function
        ``(S, gains, delta, wind[6 x chunk]) -> (S_all, log, n_bad)`` (:func:`chunk_of`; compiled:
        :func:`chunk_source`).
    """
    terms = tuple(terms)
    key = _chunk_key(controller, scenario, terms, chunk, backend)
    if key not in CHUNK_MEMO:
        step = closed_loop_step(controller, scenario, terms)
        fn = chunk_of(step, chunk)
        if backend == "c":
            fn, so = jit.compile_source(*chunk_source(step, chunk), fallback=fn)
        if backend == "c" and so is not None:  # nothing to ship when the cache fell back to the VM
            ARTEFACTS[key] = {"name": fn.name(), "file": so.name, "sha256": _sha256(disk_cache.read_entry(so)),
                              "key": _key_digest(key), "path": str(so)}  # (the cache, or this process's own folder)
        CHUNK_MEMO[key] = fn
    return CHUNK_MEMO[key]


def chunk_artefact(controller: Controller, scenario: Scenario, terms: tuple[str, ...], chunk: int,
                   with_data: bool = False) -> dict[str, Any] | None:
    """The compiled library of a chunk built (or loaded) in this process, to ship to other processes.

    Parameters
    ----------
    controller, scenario, terms, chunk
        As for :func:`chunk_function` (backend "c").
    with_data : bool, default False
        Include the library's bytes (``"data"``) for a worker without this disk cache.

    Returns
    -------
    dict or None
        ``{"name", "file", "sha256", "key"[, "data"]}`` (``key``: digest of what the chunk
        computes, checked by :func:`load_chunk_artefact`); None when it was not compiled here.
    """
    art = ARTEFACTS.get(_chunk_key(controller, scenario, terms, chunk, "c"))
    if art is None:
        return None
    out: dict[str, Any] = {k: v for k, v in art.items() if k != "path"}  # a path means nothing elsewhere
    if with_data:
        out["data"] = disk_cache.read_entry(Path(art["path"]))
    return out


def load_chunk_artefact(controller: Controller, scenario: Scenario, terms: tuple[str, ...], chunk: int,
                        artefact: dict[str, Any]) -> bool:
    """Put a shipped compiled chunk in this process's memo without rebuilding its CasADi graph.

    The library is looked up in the disk cache of :mod:`heli_sym.jit` by its file name (the
    content hash computed once where it was built); when it is not there and the artefact
    carries its bytes, they are written to the cache (atomically).  Either way the file's
    SHA-256 must match the artefact's, and the artefact must have been built for the same
    memo key (controller, plant, scenario, disturbance parts, chunk): a campaign whose runs
    of one build key differ there (a sweep of ``gust.w20_knots`` through 0) builds the others.

    Parameters
    ----------
    controller, scenario, terms, chunk
        As for :func:`chunk_function` (backend "c"); they make the memo key.
    artefact : dict
        :func:`chunk_artefact`'s result.

    Returns
    -------
    bool
        Whether the chunk is now in the memo (False: not available here, build it instead).
    """
    key = _chunk_key(controller, scenario, terms, chunk, "c")
    if key in CHUNK_MEMO:
        return True
    if artefact.get("key") != _key_digest(key):  # built for another run (e.g. other disturbance parts): not this one
        return False
    name, file = str(artefact.get("name", "")), str(artefact.get("file", ""))
    if not name or not file or Path(file).name != file:
        return False
    path = jit.cache_dir() / file
    data = artefact.get("data")
    if path.exists():
        try:
            if _sha256(disk_cache.read_entry(path)) != artefact.get("sha256"):
                return False
        except OSError:  # a folder or a FIFO where the library belongs: build it instead
            return False
    elif isinstance(data, bytes) and _sha256(data) == artefact.get("sha256"):
        if not disk_cache.write_cached(path, data):  # atomic, its checksum file last: never half-written in the cache
            return False
    else:
        return False
    CHUNK_MEMO[key] = ca.external(name, str(path))
    ARTEFACTS[key] = {"name": name, "file": file, "sha256": str(artefact["sha256"]), "key": _key_digest(key),
                      "path": str(path)}
    return True


def scenario_key(scenario: Scenario) -> str:
    """A stable text key of everything that defines ``scenario`` (memo keys of compiled chunks)."""
    return json.dumps(scenario.to_dict(), sort_keys=True, default=str)
