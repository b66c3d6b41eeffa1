"""The layout rules of docs/ARCHITECTURE.md, checked on the source (issue 12)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "heli_sym"
LAYERS = ["core", "model", "control", "sim", "codegen", "verify", "plots", "campaign", "analysis", "report", "cli"]
MAX_LINES = 700
#: Top-level modules of the executable's layer beside cli.py: above every stage.
CLI_MODULES = ("__main__", "entry", "cli_inputs")


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _layer(mod: str) -> int:
    parts = mod.split(".")
    if len(parts) == 1 or parts[1] in CLI_MODULES:
        return LAYERS.index("cli") if len(parts) == 2 else 0
    head = parts[1]
    return LAYERS.index(head) if head in LAYERS else 0


def _imports(mod: str, path: Path) -> list[tuple[str, list[str], int]]:
    """(imported heli_sym module, names, line) for every import, module-level or nested."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(pkg[: len(pkg) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "heli_sym":
                continue
            names = [a.name for a in node.names]
            sub = [f"{base}.{n}" for n in names if f"{base}.{n}" in MODULES]
            out.append((base, [n for n in names if f"{base}.{n}" not in MODULES], node.lineno))
            out += [(s, [], node.lineno) for s in sub]
        elif isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names if a.name.split(".")[0] == "heli_sym"]
    return out


def test_layer_order_and_no_cycles():
    bad = []
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for mod, path in MODULES.items():
        for target, _, line in _imports(mod, path):
            if target not in MODULES or target == "heli_sym":
                continue
            graph[mod].add(target)
            if _layer(target) > _layer(mod):
                bad.append(f"{path.relative_to(PKG.parent)}:{line} imports {target} (a later layer)")
    assert not bad, "\n".join(bad)

    def reach(a: str, b: str) -> bool:
        seen, todo = set(), [a]
        while todo:
            for c in graph[todo.pop()]:
                if c == b:
                    return True
                if c not in seen:
                    seen.add(c)
                    todo.append(c)
        return False

    cycles = sorted({tuple(sorted((a, b))) for a in graph for b in graph[a]
                     if reach(b, a) and not a.startswith(b + ".") and not b.startswith(a + ".")})
    assert not cycles, cycles


def test_no_private_names_across_modules():
    bad = []
    for mod, path in MODULES.items():
        for target, names, line in _imports(mod, path):
            bad += [f"{path.relative_to(PKG.parent)}:{line} imports {target}.{n}" for n in names
                    if n.startswith("_") and n != "__version__"]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_module_size_and_all(mod):
    path = MODULES[mod]
    text = path.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_LINES, f"{mod} has {len(text.splitlines())} lines"
    if path.name != "__main__.py":
        assert "__all__" in text, f"{mod} has no __all__"


def test_own_modules_imported_plainly():
    bad = []
    for mod, path in MODULES.items():
        text = path.read_text(encoding="utf-8")
        tree = ast.parse(text)
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") in ("import_module", "find_spec"):
                arg = node.args[0] if node.args else None
                if isinstance(arg, (ast.Constant, ast.JoinedStr)) and "heli_sym" in ast.unparse(arg):
                    bad.append(f"{mod}:{node.lineno} {ast.unparse(node)}")
    assert not bad, "\n".join(bad)


def test_no_c_or_makefile_text_in_python():
    markers = ("#include <", "int main(", "\n.PHONY")
    bad = [m for m, p in MODULES.items() if any(k in p.read_text(encoding="utf-8") for k in markers)]
    assert not bad, f"C or Makefile text inside Python modules: {bad} (keep templates in templates/)"


def test_architecture_doc_names_every_subpackage():
    doc = (PKG.parent / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    subpackages = sorted({p.parent.name for p in PKG.glob("*/__init__.py")})
    missing = [s for s in subpackages if f"**{s}/**" not in doc]
    assert not missing, f"docs/ARCHITECTURE.md does not describe {missing}"


def _rooms(doc: str) -> dict[str, str]:
    """The text of each bullet of ARCHITECTURE.md's "The rooms", keyed by its room (``core``, ``model``, ...)."""
    rooms_text = doc.split("## The rooms", 1)[1].split("\n## ", 1)[0]
    rooms: dict[str, str] = {}
    for bullet in re.split(r"\n(?=- \*\*)", rooms_text):
        m = re.match(r"- \*\*([a-z_.]+?)/?\*\*", bullet.strip())
        if m:
            rooms[m.group(1)] = bullet
    return rooms


def test_architecture_doc_names_every_module_in_its_room():
    doc = (PKG.parent / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    rooms = _rooms(doc)
    missing = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        if path.name in ("__init__.py", "__main__.py") or rel.parts[0] in ("templates", "data"):
            continue
        room = "core" if len(rel.parts) == 1 else rel.parts[0]
        name = "cli.py" if rel.as_posix() == "cli.py" else path.stem
        if room == "core" and path.stem in ("cli", *CLI_MODULES):  # the executable's layer, above every stage
            room = "cli.py"
        if f"`{name}`" not in rooms.get(room, "") and not (name == "cli.py" and room in rooms):
            missing.append(f"{rel} (room {room})")
    assert not missing, "docs/ARCHITECTURE.md does not name: " + ", ".join(missing)
