"""What both C exports share: CasADi code generation, C number text, the plant and the templates.

:func:`generate_c` runs CasADi's code generator in memory and checks the
result for mutable static data (the wrappers promise reentrancy); :func:`c_double`,
:func:`c_array` and :func:`c_rows` write numbers as C text that parses back
exactly; :func:`plant_functions` builds the plant Functions every export ships
(``<prefix>_plant``, ``<prefix>_plant_rk4``); :func:`render_template` renders
the files under ``heli_sym/codegen/templates/`` through the one Jinja
environment of :func:`template_env`.  The SX controllers' export is
:mod:`heli_sym.codegen.controller`, the NMPC's :mod:`heli_sym.codegen.mpc`;
:mod:`heli_sym.codegen.export` writes and checks either.
"""

from __future__ import annotations

import functools
import math
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import jinja2
import numpy as np

from heli_sym.c_runtime import rewrite_runtime
from heli_sym.conventions import CODEGEN_MARKER
from heli_sym.errors import HeliSymError
from heli_sym.model.plant import NU, NX, plant_function
from heli_sym.sim.scenario import load_scenario

__all__ = [
    "CASADI_OPTIONS",
    "C_WARN",
    "C_WARN_FLOAT",
    "CodegenError",
    "Generated",
    "REALS",
    "c_array",
    "c_double",
    "c_rows",
    "generate_c",
    "hover_example",
    "max_sizes",
    "params_lines",
    "plant_functions",
    "render_template",
    "single_precision",
    "template_env",
    "wave",
]

#: CasADi code-generation options, pinned so a change of CasADi's defaults
#: cannot change the export silently.  ``with_export`` off: no DLL visibility
#: macros (this is a static library); ``with_header``: CasADi's prototypes and
#: ``*_SZ_*`` work-size macros, parsed below.
CASADI_OPTIONS: dict[str, Any] = {
    "with_header": True,
    "with_export": False,
    "verbose": False,
    "main": False,
    "mex": False,
    "cpp": False,
    "casadi_real": "double",
    "casadi_int": "long long int",
    "indent": 2,
}
#: Warning flags the exported Makefiles use (CFLAGS only adds optimisation).
C_WARN = "-std=c99 -Wall -Wextra -Werror -pedantic"
#: The floating-point types an export can be generated for (``codegen --real``).
REALS = ("double", "float")
#: Extra warnings of a float export's controller translation unit: any implicit
#: float -> double promotion or double -> float narrowing is an error.
C_WARN_FLOAT = "-Wdouble-promotion -Wfloat-conversion"


class CodegenError(HeliSymError):
    """A controller cannot be exported (or the generated code broke an assumption)."""

    exit_code = 1


# --------------------------------------------------------------------------
# the plant Functions (shipped with every export)
# --------------------------------------------------------------------------
def plant_functions(params: Any, prefix: str) -> tuple[ca.Function, ca.Function]:
    """``<prefix>_plant`` (eq. 1, x_dot) and ``<prefix>_plant_rk4`` (one classical RK4 step).

    Parameters
    ----------
    params : HelicopterParams
        Compiled-in helicopter parameters.
    prefix : str
        C identifier prefix of the two Function names.

    Returns
    -------
    (plant, rk4) : casadi.Function
        ``plant(x[12], u[4], f_d[3], tau_d[3]) -> x_dot[12]`` and
        ``rk4(x[12], u[4], f_d[3], tau_d[3], h) -> x_next[12]``; the RK4 step
        holds u, f_d and tau_d constant over the step (as the simulation does
        without disturbance).
    """
    f = plant_function(params)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    fd, td, h = ca.SX.sym("f_d", 3), ca.SX.sym("tau_d", 3), ca.SX.sym("h")
    plant = ca.Function(f"{prefix}_plant", [x, u, fd, td], [f(x, u, fd, td)],
                        ["x", "u", "f_d", "tau_d"], ["x_dot"])
    k1 = f(x, u, fd, td)
    k2 = f(x + h / 2 * k1, u, fd, td)
    k3 = f(x + h / 2 * k2, u, fd, td)
    k4 = f(x + h * k3, u, fd, td)
    rk4 = ca.Function(f"{prefix}_plant_rk4", [x, u, fd, td, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
                      ["x", "u", "f_d", "tau_d", "h"], ["x_next"])
    return plant, rk4


# --------------------------------------------------------------------------
# CasADi code generation
# --------------------------------------------------------------------------
#: The static data of CasADi's memory pool of a solver Function (one slot per
#: ``CASADI_MAX_NUM_THREADS``; ``checkout``/``release`` hand out the slots).
_POOL_LINE = re.compile(r"static (int casadi_f\d+_(mem_counter|unused_stack_counter|ref_counter) = -?\d+;"
                        r"|int casadi_f\d+_unused_stack\[CASADI_MAX_NUM_THREADS\];"
                        r"|struct casadi_\w+_data casadi_f\d+_mem\[CASADI_MAX_NUM_THREADS\];)$")


@dataclass
class Generated:
    """CasADi's C file and header for a set of Functions, and their work sizes."""

    source: str
    header: str
    sizes: dict[str, dict[str, int]]  # function -> {"ARG","RES","IW","W"}


def generate_c(basename: str, functions: list[ca.Function], memory_pool: tuple[str, ...] = (),
               real: str = "double") -> Generated:
    """Run CasADi's CodeGenerator on ``functions`` into ``<basename>.c`` / ``.h`` (in memory).

    Parameters
    ----------
    basename : str
        File stem; also CasADi's prefix of internal symbols (``<basename>_...``).
    functions : list of casadi.Function
        Exposed under their own names, with :data:`CASADI_OPTIONS`.
    memory_pool : tuple of str, default ()
        Names of the functions allowed to keep CasADi's static memory pool
        (``casadi_fN_mem[CASADI_MAX_NUM_THREADS]`` and its counters, as
        generated for ``nlpsol`` solvers); every other function must be
        free of memory objects and the file free of any other mutable
        static data.
    real : {"double", "float"}, default "double"
        CasADi's ``casadi_real``.  For ``"float"`` the source is also passed
        through :func:`single_precision` (``f`` literals, ``sinf`` ...), so it
        has no double arithmetic.

    Returns
    -------
    Generated
        Source, header and the ``*_SZ_*`` work sizes read from the header; both files open with
        a comment line holding :data:`heli_sym.conventions.CODEGEN_MARKER` (``heli-sym codegen``
        replaces no file without it).

    Raises
    ------
    CodegenError
        The generated code keeps mutable static state or needs a memory
        object beyond what ``memory_pool`` allows.
    """
    if real not in REALS:
        raise CodegenError(f"unknown real type {real!r}; choose one of {', '.join(REALS)}")
    gen = ca.CodeGenerator(f"{basename}.c", dict(CASADI_OPTIONS, casadi_real=real))
    for fn in functions:
        gen.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(tmp + "/")
        source = (Path(tmp) / f"{basename}.c").read_text()
        header = (Path(tmp) / f"{basename}.h").read_text()
    source = rewrite_runtime(source)  # the same numbers, faster helpers (heli_sym.c_runtime)
    if real == "float":
        source = single_precision(source)
    sizes = {}
    for fn in functions:
        sz = {}
        for key in ("ARG", "RES", "IW", "W"):
            m = re.search(rf"^#define {re.escape(fn.name())}_SZ_{key} (\d+)$", header, re.M)
            if not m:
                raise CodegenError(f"{basename}.h: no {fn.name()}_SZ_{key} macro (CasADi {ca.__version__})")
            sz[key] = int(m.group(1))
        sizes[fn.name()] = sz
        if fn.name() in memory_pool:
            continue
        if not re.search(rf"int {re.escape(fn.name())}_checkout\(void\) \{{\n\s*return 0;\n\}}", source):
            raise CodegenError(f"{fn.name()}: generated code needs a memory object; the wrapper does not manage one")
    for line in source.splitlines():
        allowed = line.startswith("static const ") or re.match(r"static \w+ casadi_\w+\(", line)
        if memory_pool and _POOL_LINE.match(line):
            allowed = True
        if line.startswith("static ") and not allowed:
            raise CodegenError(f"{basename}.c has mutable static data ({line.strip()!r}); "
                               "the wrapper would not be reentrant")
    mark = f"/* {CODEGEN_MARKER} (CasADi {ca.__version__}'s code generator's output, below). */\n"
    return Generated(mark + source, mark + header, sizes)


#: C99 <math.h> functions of double whose float variant is the name + ``f``.
_MATH_FUNCTIONS = ("acos", "acosh", "asin", "asinh", "atan", "atan2", "atanh", "cbrt", "ceil", "copysign", "cos",
                   "cosh", "erf", "erfc", "exp", "exp2", "expm1", "fabs", "floor", "fmax", "fmin", "fmod", "hypot",
                   "log", "log10", "log1p", "log2", "pow", "round", "sin", "sinh", "sqrt", "tan", "tanh", "trunc")
#: One C token the single-precision pass looks at: a comment or string (kept),
#: a double math call or a floating literal without suffix (rewritten).
_C_TOKEN = re.compile(r"(?P<keep>/\*.*?\*/|//[^\n]*|\"(?:\\.|[^\"\\])*\"|'(?:\\.|[^'\\])*')"
                      r"|(?<![\w.])(?P<call>" + "|".join(_MATH_FUNCTIONS) + r")(?=\s*\()"
                      r"|(?<![\w.])(?P<lit>(?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])",
                      re.S)


def single_precision(source: str) -> str:
    """Rewrite generated C so that it does float arithmetic only.

    CasADi's ``casadi_real=float`` changes the type, but the code still calls
    the double functions of ``<math.h>`` (``sin``, ``pow``, ``fabs``...) and
    writes unsuffixed (double) literals, so each such operation is promoted to
    double -- emulated in software on a single-precision FPU.  This pass,
    outside comments and string literals only, appends ``f`` to every
    floating literal (``2.`` -> ``2.f``, ``9.81e+00`` -> ``9.81e+00f``) and
    maps every call of a C99 double math function to its float variant
    (``sin(`` -> ``sinf(``); identifiers that merely contain such a name
    (``casadi_fabs``) are untouched.  Integer literals stay (they convert
    exactly).  Exported float builds are compiled with ``-Wdouble-promotion
    -Wfloat-conversion -Werror`` to prove nothing was missed.

    Parameters
    ----------
    source : str
        C text (CasADi output generated with ``casadi_real=float``).

    Returns
    -------
    str
    """
    def sub(m: re.Match) -> str:
        if m.group("keep") is not None:
            return m.group("keep")
        if m.group("call") is not None:
            return m.group("call") + "f"
        return m.group("lit") + "f"

    return _C_TOKEN.sub(sub, source)


def max_sizes(gen: Generated) -> dict[str, int]:
    """Work sizes of a generated file: the max over its Functions, at least 1 (C99 has no empty arrays).

    Parameters
    ----------
    gen : Generated
        The output of :func:`generate_c`.

    Returns
    -------
    dict of str to int
        ``{"ARG", "RES", "IW", "W"}`` sizes of the wrapper's work struct.
    """
    return {k: max(1, *(s[k] for s in gen.sizes.values())) for k in ("ARG", "RES", "IW", "W")}


# --------------------------------------------------------------------------
# numbers as C text
# --------------------------------------------------------------------------
def c_double(v: float) -> str:
    """Shortest round-trip decimal of ``v`` as a C double literal.

    Parameters
    ----------
    v : float
        Finite number.

    Returns
    -------
    str
        ``repr(v)`` with ``.0`` appended to integers; parses back to ``v`` exactly.
    """
    v = float(v)
    if not math.isfinite(v):
        raise CodegenError(f"cannot write non-finite {v} as a C constant")
    text = repr(v)
    return text if any(c in text for c in ".en") else text + ".0"


def c_array(values: Any, indent: str = "    ", per_line: int = 4) -> str:
    """Comma-separated C doubles, ``per_line`` per line (no braces).

    Parameters
    ----------
    values : array_like
        Flattened in C order.
    indent : str
        Prefix of continuation lines.
    per_line : int
        Numbers per line.

    Returns
    -------
    str
    """
    vals = [c_double(v) for v in np.asarray(values, float).ravel()]
    lines = [", ".join(vals[i:i + per_line]) for i in range(0, len(vals), per_line)]
    return (",\n" + indent).join(lines)


def c_rows(matrix: Any, indent: str = "    ") -> str:
    """Rows of a 2-D array as brace-enclosed C initialisers (``{ a, b }, { c, d }``).

    Parameters
    ----------
    matrix : array_like
        One initialiser per row.
    indent : str
        Prefix of continuation lines.

    Returns
    -------
    str
    """
    rows = np.atleast_2d(np.asarray(matrix, float))
    inner = indent + "  "
    return (",\n" + indent).join("{ " + c_array(r, inner) + " }" for r in rows)


def wave(n: int, a: float, b: float) -> np.ndarray:
    """``sin(a k + b)``, k = 0..n-1: deterministic, varied test inputs (no RNG).

    Parameters
    ----------
    n : int
        Length.
    a, b : float
        Frequency and phase.

    Returns
    -------
    numpy.ndarray
    """
    return np.sin(a * np.arange(n) + b)


def params_lines(params: Any) -> list[str]:
    """The compiled-in helicopter parameters as ``name = value [unit]`` lines (READMEs and headers).

    Parameters
    ----------
    params : HelicopterParams

    Returns
    -------
    list of str
    """
    d = params.to_dict()

    def fmt(v: Any) -> str:
        if isinstance(v, list):
            return "(" + ", ".join(fmt(x) for x in v) + ")"
        return c_double(v)

    units = {"m": "kg", "g": "m/s^2", "Z_w": "1/s", "Z_col": "m/(rad s^2)", "J": "kg m^2 (diagonal)",
             "A": "1/s", "B": "1/s^2"}
    return [f"{k} = {fmt(v)} [{units.get(k, '')}]" for k, v in d.items()]


def hover_example() -> tuple[Any, np.ndarray, np.ndarray]:
    """The hover scenario of the exported ``main.c`` and its reference at t = 0 (``P^(0..4)``, ``psi^(0..2)``).

    Returns
    -------
    (scenario, P0, psi0)
        The ``hover`` scenario and its (constant) reference.

    Raises
    ------
    CodegenError
        The reference is not constant (the examples hold it).
    """
    hover = load_scenario("hover")
    P0, psi0 = hover.reference.evaluate(0.0)
    for t in (0.5, 3.0, hover.duration):
        P, psi = hover.reference.evaluate(t)
        if not (np.array_equal(P, P0) and np.array_equal(psi, psi0)):
            raise CodegenError("the hover reference is not constant; the exported example assumes it is")
    return hover, P0, psi0


# --------------------------------------------------------------------------
# templates
# --------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def template_env() -> jinja2.Environment:
    """The Jinja environment of every exported text file (``heli_sym/codegen/templates/``).

    Returns
    -------
    jinja2.Environment
        Strict (an undefined name is an error), no autoescape, block tags
        trimmed, the final newline kept.  The shared C macros are
        ``macros.c.j2`` (``{% from "macros.c.j2" import ... %}``).
    """
    return jinja2.Environment(loader=jinja2.PackageLoader("heli_sym.codegen", "templates"),
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True, trim_blocks=True,
                              lstrip_blocks=True, autoescape=False)


def render_template(name: str, context: dict[str, Any]) -> str:
    """Render the template ``name`` of ``heli_sym/codegen/templates/`` with ``context``.

    Parameters
    ----------
    name : str
        Template file name, e.g. ``"controller.h.j2"``.
    context : dict
        Template variables.

    Returns
    -------
    str
        The text; ``{{ marker }}`` in a template is :data:`heli_sym.conventions.CODEGEN_MARKER`, which
        every exported file carries in its first lines.
    """
    return template_env().get_template(name).render({**context, "marker": CODEGEN_MARKER})
