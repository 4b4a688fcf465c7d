"""Import-boundary check: layers only look down."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "incipient"
ORDER = {"kernels": 0, "_validate": 0, "_lazy": 0,
         "units": 0, "paper": 0, "blocks": 1, "faults": 1, "results": 1, "plants": 2,
         "models": 2, "observers": 2, "simulation": 3, "learning": 3, "presets": 3, "trust": 3, "experiments": 4, "io": 4,
         "plotting": 4, "plotting_report": 4, "monitor": 5, "fleet": 6, "studies": 6, "report": 6, "cli": 7}


def _layer(parts):
    return ORDER.get(parts[0].removesuffix(".py"))


def _imports(path):
    rel = path.relative_to(SRC).parts
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = list(rel[: len(rel) - node.level])
            mod = base + (node.module.split(".") if node.module else [])
            if mod:
                yield mod


@pytest.mark.parametrize("path", sorted(p for p in SRC.rglob("*.py") if p.name != "__init__.py" or p.parent != SRC),
                         ids=lambda p: str(p.relative_to(SRC)))
def test_imports_only_look_down(path):
    own = _layer(path.relative_to(SRC).parts)
    for mod in _imports(path):
        target = _layer(mod)
        if own is None or target is None:
            continue
        assert target <= own, f"{path.relative_to(SRC)} imports {'.'.join(mod)} (a higher layer)"
        if own == 0:
            assert mod[0] == "kernels" or path.parts[-2] != "kernels", "kernels import only kernels"
