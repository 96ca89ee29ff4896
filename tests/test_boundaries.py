"""Import boundaries: the maths never loads the simulator, the RL stack or torch, and no
module imports a higher layer (docs/architecture.md, "Layers").

The rule kept for the maths: the maths modules (mechanics, geometry, belief, estimation)
import no mujoco, gymnasium, torch or stable_baselines3 themselves (their source), and
importing them loads no mujoco, torch or stable_baselines3. Gymnasium may be loaded, by
``poke_gym/__init__.py``'s plain ``register`` call: it adds ~3% to the maths' import
(``python -m benchmarks.bench_import``).

The layer order (:data:`LAYERS`, lowest first): the package root (``PARAMETER_NAMES``, the
registration) and ``poke_gym.atomic``; mechanics; geometry and belief; estimation; logs and
sim; envs; agents; training. A module may import its own layer and the layers below it,
never one above. The one exception (:data:`EXCEPTIONS`) is a type hint.
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys
from collections.abc import Iterable

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PURE = ("mechanics", "geometry", "belief", "estimation")
FORBIDDEN = ("mujoco", "gymnasium", "torch", "stable_baselines3")
"""Never imported by the maths' source."""
NOT_LOADED = ("mujoco", "torch", "stable_baselines3")
"""Never loaded by importing the maths (gymnasium is: importing poke_gym registers the env)."""


def _imported_roots(path: pathlib.Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    roots: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def test_pure_packages_have_no_forbidden_imports_in_source():
    offenders = []
    for pkg in PURE:
        for path in sorted((ROOT / "poke_gym" / pkg).rglob("*.py")):
            bad = _imported_roots(path) & set(FORBIDDEN)
            if bad:
                offenders.append(f"{path.relative_to(ROOT)}: {sorted(bad)}")
    assert not offenders, "pure modules import forbidden packages:\n" + "\n".join(offenders)


def test_importing_pure_packages_loads_no_forbidden_module():
    modules = []
    for pkg in PURE:
        for path in sorted((ROOT / "poke_gym" / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            modules.append(".".join(parts))
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        f"bad = sorted(r for r in {NOT_LOADED!r} if r in sys.modules)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == "", f"importing the maths loaded: {out.stdout.strip()}"


# ------------------------------------------------------------------ the layer order
LAYERS: tuple[tuple[str, ...], ...] = (
    ("poke_gym", "poke_gym.atomic"),
    ("poke_gym.mechanics",),
    ("poke_gym.geometry", "poke_gym.belief"),
    ("poke_gym.estimation",),
    ("poke_gym.logs", "poke_gym.sim"),
    ("poke_gym.envs",),
    ("agents",),
    ("training",),
)
"""Lowest first; each entry a package (with everything under it) or a single module."""

EXCEPTIONS: dict[tuple[str, str], str] = {
    ("poke_gym.mechanics.newton_euler", "poke_gym.belief.observation"):
        "type hint only (under TYPE_CHECKING): implied_table_wrench reads the fields of the "
        "belief's Observation record; at run time mechanics imports nothing above it "
        "(test_mechanics_loads_no_higher_layer)",
}
"""Imports of a higher layer allowed, with the reason; each must be type-only."""

Edge = tuple[str, str, bool]
"""(importing module, imported module, the import is under ``if TYPE_CHECKING:``)."""


def module_name(path: pathlib.Path, root: pathlib.Path = ROOT) -> str:
    """Dotted name of a source file under ``root``."""
    rel = path.relative_to(root).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the import nodes inside ``if TYPE_CHECKING:`` blocks."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for sub in node.body:
                inside.update(id(n) for n in ast.walk(sub))
    return inside


def import_edges(name: str, source: str, is_package: bool, known: set[str]) -> list[Edge]:
    """Every import of one module that names a module in ``known`` (relative ones resolved).

    ``from a.b import c`` counts as an import of ``a.b.c`` when that is a known module, else of
    ``a.b``. Imports inside functions count (they run too).
    """
    tree = ast.parse(source)
    typed = _type_checking_nodes(tree)
    package = name if is_package else name.rpartition(".")[0]
    edges: list[Edge] = []
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                       for a in node.names]
        for t in targets:
            while t and t not in known:  # ``import a.b.c`` of a function-less path
                t = t.rpartition(".")[0]
            if t and t != name:
                edges.append((name, t, id(node) in typed))
    return edges


def layer_of(module: str, layers: tuple[tuple[str, ...], ...] = LAYERS) -> int:
    """Index of the layer holding ``module`` (longest matching prefix)."""
    best, best_len = -1, -1
    for k, entries in enumerate(layers):
        for e in entries:
            if (module == e or module.startswith(e + ".")) and len(e) > best_len:
                best, best_len = k, len(e)
    if best < 0:
        raise ValueError(f"module {module!r} is in no layer")
    return best


def layer_violations(edges: Iterable[Edge], layers: tuple[tuple[str, ...], ...] = LAYERS,
                     exceptions: dict[tuple[str, str], str] | None = None) -> list[str]:
    """Imports of a higher layer not excused (an excuse holds for type-only imports only)."""
    exceptions = EXCEPTIONS if exceptions is None else exceptions
    bad = []
    for src, dst, type_only in edges:
        if layer_of(dst, layers) > layer_of(src, layers):
            if type_only and (src, dst) in exceptions:
                continue
            bad.append(f"{src} (layer {layer_of(src, layers)}) imports {dst} "
                       f"(layer {layer_of(dst, layers)}){' [type only]' if type_only else ''}")
    return sorted(set(bad))


def repo_edges() -> list[Edge]:
    """The import graph of poke_gym, agents and training."""
    paths = {module_name(p): p for top in ("poke_gym", "agents", "training")
             for p in sorted((ROOT / top).rglob("*.py"))}
    known = set(paths)
    return [e for m, p in paths.items()
            for e in import_edges(m, p.read_text(), p.name == "__init__.py", known)]


def test_no_module_imports_a_higher_layer():
    edges = repo_edges()
    assert len(edges) > 200, "the import graph looks empty: the checker reads nothing"
    bad = layer_violations(edges)
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)
    used = {(s, d) for s, d, _ in edges}
    stale = [k for k in EXCEPTIONS if k not in used]
    assert not stale, f"exceptions no longer needed (remove them): {stale}"


TOY_LAYERS = (("low",), ("mid",), ("high",))
TOY_KNOWN = {"low", "low.a", "mid", "mid.b", "high", "high.c"}


@pytest.mark.parametrize("source, expected", [
    ("import low.a\nfrom mid import b\n", []),
    ("from high import c\n", ["mid.b (layer 1) imports high.c (layer 2)"]),
    ("def f():\n    import high.c\n", ["mid.b (layer 1) imports high.c (layer 2)"]),
    ("from ..high import c\n", ["mid.b (layer 1) imports high.c (layer 2)"]),
    ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from high.c import X\n",
     ["mid.b (layer 1) imports high.c (layer 2) [type only]"]),
])
def test_the_layer_checker_on_a_toy_graph(source, expected):
    edges = import_edges("mid.b", source, False, TOY_KNOWN)
    assert layer_violations(edges, TOY_LAYERS, exceptions={}) == expected


def test_an_exception_excuses_a_type_only_import_only():
    typed = [("mid.b", "high.c", True)]
    run_time = [("mid.b", "high.c", False)]
    excuse = {("mid.b", "high.c"): "a type hint"}
    assert layer_violations(typed, TOY_LAYERS, exceptions=excuse) == []
    assert layer_violations(run_time, TOY_LAYERS, exceptions=excuse) == [
        "mid.b (layer 1) imports high.c (layer 2)"]


def test_a_bad_import_in_a_real_module_is_caught(tmp_path):
    # a copy of a real mechanics module with one import of the env added
    src = (ROOT / "poke_gym" / "mechanics" / "rigid.py").read_text()
    bad = src + "\nfrom poke_gym.envs.poke_v0 import UnknownObjectPokeEnv  # noqa\n"
    known = {module_name(p) for top in ("poke_gym",) for p in (ROOT / top).rglob("*.py")}
    edges = import_edges("poke_gym.mechanics.rigid", bad, False, known)
    assert layer_violations(edges) == [
        "poke_gym.mechanics.rigid (layer 1) imports poke_gym.envs.poke_v0 (layer 5)"]


def test_mechanics_loads_no_higher_layer():
    modules = [module_name(p) for p in sorted((ROOT / "poke_gym" / "mechanics").rglob("*.py"))]
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print(','.join(sorted(m for m in sys.modules if m.startswith('poke_gym.')"
        " and not m.startswith('poke_gym.mechanics'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == "", f"importing mechanics loaded: {out.stdout.strip()}"
