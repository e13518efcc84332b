"""The layout page (docs/layout.md) is the map: every module imports only modules listed above it, between the
layer folders and inside each; the old import paths that scripts use keep working."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = {"biflag", "biflag._jit"}  # the package itself (its version) and the numba options


def _layout() -> list[str]:
    """Modules of docs/layout.md's first layout block, in order: `biflag/x.py` lines, and the `name.py` lines
    indented under a `biflag/folder/` line."""
    page = (ROOT / "docs" / "layout.md").read_text()
    block = page[page.index("## Layout"):].split("```")[1]
    modules, folder = [], None
    for line in block.splitlines():
        if m := re.match(r"biflag/(\w+)/\s", line):
            folder = m.group(1)
        elif m := re.match(r"biflag/(\w+)\.py\s", line):
            modules.append(f"biflag.{m.group(1)}")
        elif (m := re.match(r" {4}(\w+)\.py\s", line)) and folder:
            modules.append(f"biflag.{folder}.{m.group(1)}")
    return modules


def _imports(path: Path) -> set[str]:
    """biflag modules a source file imports, anywhere in it (`from biflag.x import y`: biflag.x.y if that is a
    module, else biflag.x)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("biflag"):
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                found.add(sub if _source(sub) else node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("biflag")}
    return found


def _source(module: str) -> Path | None:
    path = ROOT.joinpath(*module.split("."))
    return next((p for p in (path.with_suffix(".py"), path / "__init__.py") if p.exists()), None)


def test_every_module_is_in_the_layout_and_imports_only_upwards():
    layout = _layout()
    assert len(layout) == len(set(layout))
    sources = [p for p in (ROOT / "biflag").rglob("*.py") if p.name != "__init__.py"]
    listed = {".".join(p.relative_to(ROOT).with_suffix("").parts) for p in sources} - BASE
    assert listed == set(layout) - BASE, "docs/layout.md lists other modules than biflag/ holds"
    for path in sources:
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if module in BASE:
            continue
        own = layout.index(module)
        for imported in _imports(path) - BASE:
            if imported in {"biflag.model", "biflag.training", "biflag.data", "biflag.analysis", "biflag.figures"}:
                raise AssertionError(f"{module} imports the package {imported}: import its module")
            assert imported in layout and layout.index(imported) <= own, f"{module} imports {imported}, listed below it"


def test_the_layer_packages_import_nothing_but_lazily_the_kernel():
    for init in (ROOT / "biflag").glob("*/__init__.py"):
        imported = _imports(init) - BASE
        assert imported <= {"biflag.model.kernel"}, f"{init.relative_to(ROOT)} imports {imported}"


def test_the_old_import_paths_of_the_noise_reference_keep_working():
    """What a separate implementation (the noise reference) imports: biflag.params.Params and thermal_kicks,
    biflag.policies.sign_policy, biflag.model.population_integrals(..., kicks=, realization=) and Integrals.speed."""
    import numpy as np

    from biflag.model import kernel, params, policies
    from biflag.model import population_integrals as lazy
    from biflag.params import Params, thermal_kicks
    from biflag.policies import sign_policy

    assert (Params, thermal_kicks, sign_policy, lazy) == (params.Params, params.thermal_kicks, policies.sign_policy,
                                                          kernel.population_integrals)
    p = Params(R_b=5.0, kT=0.01)
    kicks = np.stack([thermal_kicks([1, k], 50) for k in range(2)])
    out = lazy([sign_policy(0.0, 9.0, -0.5)] * 2, p, p.initial_positions(), 50, kicks=kicks, realization=[0, 1])
    assert out.speed.shape == (2,) and out.speed[0] != out.speed[1]
