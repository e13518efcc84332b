"""The layout page (docs/layout.md) is the map: every module imports only modules listed above it."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = {"biflag", "biflag._jit"}  # the package itself (its version) and the numba options


def _layout() -> list[str]:
    """Module entries of docs/layout.md's layout block, in order (biflag/analysis/ as one entry)."""
    page = (ROOT / "docs" / "layout.md").read_text()
    block = page[page.index("## Layout"):]
    return [m.rstrip("/").replace("/", ".").removesuffix(".py") for m in re.findall(r"^(biflag/\S+)", block, re.M)]


def _imports(path: Path) -> set[str]:
    """biflag modules a source file imports, anywhere in it."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("biflag"):
            found |= {f"{node.module}.{a.name}" if node.module == "biflag" else node.module for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("biflag")}
    return found


def _entry(module: str, layout: list[str]) -> int | None:
    for i, entry in enumerate(layout):
        if module == entry or module.startswith(entry + "."):
            return i
    return None


def test_every_module_is_in_the_layout_and_imports_only_upwards():
    layout = _layout()
    sources = [p for p in (ROOT / "biflag").rglob("*.py") if p.name != "__init__.py"]
    for path in sources:
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if module in BASE:
            continue
        own = _entry(module, layout)
        assert own is not None, f"{module} is missing from docs/layout.md"
        for imported in _imports(path) - BASE:
            other = _entry(imported, layout)
            assert other is not None and other <= own, f"{module} imports {imported}, listed below it"
