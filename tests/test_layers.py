"""The layers of docs/architecture.md: a module imports only from its own layer or below.

The import graph is read from the source (``ast``: every ``import`` and ``from ... import``,
module level or inside functions), so a lazy import counts like any other.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: layer -> modules (a package name stands for its sub-modules), lowest first; the same
#: table as docs/architecture.md
LAYERS: dict[str, tuple[str, ...]] = {
    "engine": ("fccf.exceptions", "fccf.atomic", "fccf.engine"),
    "body models and motion data": ("fccf.bodies", "fccf.motion"),
    "gait": ("fccf.gait", "fccf"),
    "muscles": ("musclealloc.exceptions", "musclealloc.muscles", "musclealloc.scaling"),
    "allocation": ("musclealloc.allocation",),
    "studies": ("musclealloc.studies",),
    "app": ("musclealloc.app", "musclealloc"),
}
#: imports across the layers upwards, each a documented compatibility alias
ALLOWED_UP = {("musclealloc.studies.analysis", "musclealloc.studies.gait")}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in SRC.rglob("*.py")}


def _layer(module: str) -> int:
    best, index = -1, None
    for i, mods in enumerate(LAYERS.values()):
        for m in mods:
            if (module == m or module.startswith(m + ".")) and len(m) > best:
                best, index = len(m), i
    assert index is not None, f"{module} is in no layer of docs/architecture.md"
    return index


def _imports(module: str) -> set[str]:
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.add(sub if sub in MODULES else target)
    return {m for m in out if m.split(".")[0] in ("fccf", "musclealloc")}


def test_every_module_has_a_layer():
    for module in MODULES:
        _layer(module)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down_the_layers(module):
    """No module imports from a layer above its own."""
    names = list(LAYERS)
    own = _layer(module)
    up = [f"{m} ({names[_layer(m)]})" for m in sorted(_imports(module))
          if _layer(m) > own and (module, m) not in ALLOWED_UP]
    assert not up, f"{module} ({names[own]}) imports from above: {', '.join(up)}"


def test_the_engine_imports_no_solver():
    """fccf, engine and biomechanics, imports no solver package (cvxpy, clarabel, highspy,
    osqp, scs, ecos) and nothing of musclealloc."""
    solvers = {"cvxpy", "clarabel", "highspy", "osqp", "scs", "ecos", "qpsolvers"}
    for module, path in MODULES.items():
        if not module.startswith("fccf"):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                     else [])
            for n in names:
                assert n.split(".")[0] not in solvers | {"musclealloc"}, (module, n)
