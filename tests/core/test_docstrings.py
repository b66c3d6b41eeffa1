"""Every keyword of the public factories is documented (python-control style)."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
from pathlib import Path

import pytest

PUBLIC = [
    ("heli_sym.verify.claims", "derive"),
    ("heli_sym.model.derivation", "derive_terms"),
    ("heli_sym.verify.run", "verify"),
    ("heli_sym.sim.loop", "simulate"),
    ("heli_sym.params", "load_gains"),
    ("heli_sym.params", "gains_from_dict"),
    ("heli_sym.sim.disturbance", "make_disturbance"),
    ("heli_sym.sim.scenario", "load_scenario"),
    ("heli_sym.control.observers", "ftdo_outputs"),
    ("heli_sym.jit", "compile_function"),
    ("heli_sym.analysis.compare", "compare"),
    ("heli_sym.codegen.export", "export"),
    ("heli_sym.report.build", "build_report"),
    ("heli_sym.campaign.monte_carlo", "montecarlo"),
    ("heli_sym.campaign.gain_sweep", "sweep"),
    ("heli_sym.sim.mpc_loop", "simulate_mpc"),
    ("heli_sym.analysis.reproduce", "reproduce"),
    ("heli_sym.analysis.reproduce_space", "load_space"),
]


@pytest.mark.parametrize("module, name", PUBLIC)
def test_every_keyword_is_documented(module, name):
    mod = importlib.import_module(module)
    fn = getattr(mod, name)
    doc = inspect.getdoc(fn) or ""
    assert "Parameters" in doc or not inspect.signature(fn).parameters, f"{module}.{name} has no Parameters section"
    params_doc = doc.split("Parameters", 1)[-1].split("Returns", 1)[0]
    missing = [p for p in inspect.signature(fn).parameters if p not in ("self", "kwargs", "args")
               and not any(line.strip().startswith(p) for line in params_doc.splitlines())]
    assert not missing, f"{module}.{name}: undocumented keywords {missing}"


# ---------------------------------------------------------------------------
# every public function of the modules below: numpydoc, every parameter documented
# ---------------------------------------------------------------------------
_PLOTS = sorted(p.stem for p in (Path(__file__).resolve().parents[2] / "heli_sym" / "plots").glob("*.py"))
NUMPYDOC_MODULES = [
    "heli_sym.model.plant",
    "heli_sym.model.printed",
    "heli_sym.model.derivation",
    "heli_sym.sim.metrics",
    "heli_sym.sim.reference",
    "heli_sym.sim.scenario",
    "heli_sym.sim.disturbance",
    "heli_sym.sim.dryden",
    "heli_sym.verify.ftdo",
    "heli_sym.verify.ftdo_simulation",
    "heli_sym.verify.ftdo_families",
    "heli_sym.verify.corrections",
    "heli_sym.verify.surface",
    "heli_sym.verify.gains",
    "heli_sym.jit",
    *(f"heli_sym.plots.{stem}" if stem != "__init__" else "heli_sym.plots" for stem in _PLOTS),
]
_HEADER_RULE = re.compile(r"-{3,}")


def _section(doc: str, title: str) -> list[str] | None:
    """Lines of the numpydoc section ``title`` (header underlined with dashes), None when absent."""
    lines = inspect.cleandoc(doc).splitlines()
    for i in range(len(lines) - 1):
        if lines[i].strip() == title and _HEADER_RULE.fullmatch(lines[i + 1].strip()):
            body = []
            for j in range(i + 2, len(lines)):
                if j + 1 < len(lines) and lines[j].strip() and _HEADER_RULE.fullmatch(lines[j + 1].strip()):
                    break  # the next section's header
                body.append(lines[j])
            return body
    return None


def _documented_names(section: list[str]) -> set[str]:
    """Names of the entries of a Parameters section: unindented ``name : type`` or ``a, b : type`` lines."""
    names = set()
    for line in section:
        if line.strip() and not line[0].isspace():
            names.update(n.strip().lstrip("*") for n in line.split(" : ", 1)[0].split(","))
    return names


def _own_doc(obj: object) -> str:
    """The object's own docstring ('' for none, and for the signature a dataclass makes up without one)."""
    doc = obj.__doc__ or ""
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj) and doc.startswith(f"{obj.__name__}("):
        return ""
    return doc


def _problems(fn: object, qualname: str) -> list[str]:
    doc = _own_doc(fn)
    if not doc.strip():
        return [f"{qualname}: no docstring"]
    lines = inspect.cleandoc(doc).splitlines()
    out = []
    if not lines[0].strip() or (len(lines) > 1 and lines[1].strip()):
        out.append(f"{qualname}: the summary is not one line followed by a blank line")
    if not inspect.isfunction(fn):
        return out
    sig = inspect.signature(fn)
    params = [p.name for p in sig.parameters.values()
              if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    section = _section(doc, "Parameters")
    if params and section is None:
        out.append(f"{qualname}: no Parameters section (parameters {params})")
    elif params:
        missing = [p for p in params if p not in _documented_names(section)]
        if missing:
            out.append(f"{qualname}: Parameters section does not document {missing}")
    if sig.return_annotation not in (inspect.Signature.empty, None, "None") and _section(doc, "Returns") is None:
        out.append(f"{qualname}: no Returns section")
    return out


@pytest.mark.parametrize("module", NUMPYDOC_MODULES)
def test_every_public_function_has_numpydoc_parameters(module):
    mod = importlib.import_module(module)
    problems = []
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if inspect.isclass(obj) or callable(obj):
            problems += _problems(inspect.unwrap(obj) if not inspect.isclass(obj) else obj, f"{module}.{name}")
    assert not problems, "\n".join(problems)


def test_numpydoc_check_catches_an_undocumented_parameter():
    def documented(a: int, b: float = 1.0, *args: int, **kwargs: int) -> int:
        """Sum.

        Parameters
        ----------
        a, b : int, float
            Terms.

        Returns
        -------
        int
        """
        return a

    def half(a: int, b: float) -> int:
        """Sum.

        Parameters
        ----------
        a : int
            ``b : float`` in the text of an entry does not count.

        Returns
        -------
        int
        """
        return a

    def bare(a: int) -> int:
        return a

    assert _problems(documented, "documented") == []
    assert _problems(half, "half") == ["half: Parameters section does not document ['b']"]
    assert _problems(bare, "bare") == ["bare: no docstring"]
