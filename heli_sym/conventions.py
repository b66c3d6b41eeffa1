"""The conventions and paper constants, written once in ``heli_sym/data/`` and read here.

Two data files are the one source of every fact that several modules need:

* ``data/paper.toml`` -- what the paper prints or heli-sym pins for a
  reproduction: the sample time :data:`H`, the run lengths, the rows of
  Tables 1-2, the controllers' roles, the reference orders the law needs;
* ``data/conventions.toml`` -- the simulation defaults the paper leaves
  unsaid, as text. ``docs/CONVENTIONS.md`` and the report's conventions
  table are generated from it (:func:`conventions_markdown`; ``heli-sym docs
  --check`` fails when the committed doc is stale).

Every other module imports the constants from here instead of repeating them.
"""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "DOCS_MARKER",
    "PAPER_TITLE", "H", "DURATIONS", "QUICK_DURATIONS", "PAPER_CONTROLLERS", "PAPER_TITLES", "SWITCHING_CONTROLLERS",
    "MPC_CONTROLLERS", "REFERENCE_ORDER_NEEDED", "PAPER_TABLE_SCENARIO", "CHATTER_FLOOR", "STATE_NAMES",
    "INPUT_NAMES", "AXES", "UNITS", "PAPER_TABLE1", "PAPER_TABLE2", "CONVENTIONS", "conventions_markdown",
    "DOC_PATH",
]


def _load(name: str) -> dict[str, Any]:
    text = resources.files("heli_sym").joinpath("data", name).read_text(encoding="utf-8")
    return tomllib.loads(text)


def _frozen(d: Mapping[str, Any]) -> dict[str, Any]:
    # plain dicts (JSON-ready); treat them as read-only
    return {k: (_frozen(v) if isinstance(v, dict) else v) for k, v in d.items()}


_PAPER = _load("paper.toml")

#: The verified paper's title, as printed.
PAPER_TITLE: str = str(_PAPER["paper"]["title"])

#: Controller and observer sample time, and the RK4 plant step [s].
H: float = float(_PAPER["time"]["h"])
#: Run lengths of section 5 [s].
DURATIONS: Mapping[str, float] = _frozen(_PAPER["time"]["durations"])
#: Run lengths of the report's ``--quick`` mode [s].
QUICK_DURATIONS: Mapping[str, float] = _frozen(_PAPER["time"]["quick_durations"])
#: The rows of Tables 1-2 in the paper's order.
PAPER_CONTROLLERS: tuple[str, ...] = tuple(_PAPER["controllers"]["paper"])
#: The paper's names of those rows.
PAPER_TITLES: Mapping[str, str] = _frozen(_PAPER["controllers"]["titles"])
#: Comparators with a discontinuous switching law (they chatter).
SWITCHING_CONTROLLERS: tuple[str, ...] = tuple(_PAPER["controllers"]["switching"])
#: The NMPC baselines (solver-based, their own simulation loop).
MPC_CONTROLLERS: tuple[str, ...] = tuple(_PAPER["controllers"]["mpc"])
#: Highest reference derivative the law uses per axis (P_r'''' in eq. 32, psi_r'' in eq. 35).
REFERENCE_ORDER_NEEDED: Mapping[str, int] = _frozen(_PAPER["reference"]["order_needed"])
#: The scenario the paper's Tables 1-2 belong to.
PAPER_TABLE_SCENARIO: str = str(_PAPER["reference"]["tables_scenario"])
#: Chattering index [rad] below which an input counts as not chattering.
CHATTER_FLOOR: float = float(_PAPER["chattering"]["floor"])
#: Names of the 12 states and the 4 inputs, and the 4 tracked axes.
STATE_NAMES: tuple[str, ...] = tuple(_PAPER["signals"]["state"])
INPUT_NAMES: tuple[str, ...] = tuple(_PAPER["signals"]["input"])
AXES: tuple[str, ...] = tuple(_PAPER["signals"]["axes"])
#: Unit of each axis and input.
UNITS: Mapping[str, str] = _frozen(_PAPER["signals"]["units"])
#: Table 1 (RMS tracking errors, m / rad) and Table 2 (RMS inputs, rad) of the paper.
PAPER_TABLE1: Mapping[str, Mapping[str, float]] = _frozen(_PAPER["table1"])
PAPER_TABLE2: Mapping[str, Mapping[str, float]] = _frozen(_PAPER["table2"])

_FACTS = {
    "h_ms": H * 1e3, "hover_s": DURATIONS["hover"], "maneuver_s": DURATIONS["maneuver"],
    "quick_hover_s": QUICK_DURATIONS["hover"], "quick_maneuver_s": QUICK_DURATIONS["maneuver"],
}
_CONV = _load("conventions.toml")

#: Every convention as ``(section, topic, text)`` (text is Markdown with inline code).
CONVENTIONS: tuple[tuple[str, str, str], ...] = tuple(
    (sec["title"], e["topic"], e["text"].format(**_FACTS)) for sec in _CONV["section"] for e in sec["entry"])

#: Where the generated conventions document lives in a checkout.
DOC_PATH = Path("docs") / "CONVENTIONS.md"


#: The line that marks ``docs/CONVENTIONS.md`` as written by ``heli-sym docs`` (which replaces no file without it).
DOCS_MARKER = "<!-- generated from heli_sym/data/conventions.toml by `heli-sym docs`; do not edit -->"


def conventions_markdown() -> str:
    """``docs/CONVENTIONS.md``: the conventions as Markdown, generated from ``data/conventions.toml``.

    Returns
    -------
    str
        The document, ending with a newline; byte-stable for the same data.
    """
    lines = [f"# {_CONV['title']}", "", DOCS_MARKER, "",
             _CONV["intro"]]
    section = None
    for sec, topic, text in CONVENTIONS:
        if sec != section:
            lines += ["", f"## {sec}"]
            section = sec
        lines.append(f"- **{topic}.** {text[:1].upper()}{text[1:]}")
    return "\n".join(lines) + "\n"
