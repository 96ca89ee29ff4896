"""The mathematics never imports the simulator, the RL stack or torch (DESIGN section 1).

The rule kept: the maths modules import no mujoco, gymnasium, torch or stable_baselines3
themselves (their source), and importing them loads no mujoco, torch or stable_baselines3.
Gymnasium may be loaded, by ``poke_gym/__init__.py``'s plain ``register`` call: it adds ~3%
to the maths' import (``python -m benchmarks.bench_import``: 31-59 ms and 68 modules,
gymnasium, farama_notifications, typing_extensions and multiprocessing, on top of 1.3-2.1 s
and 1059 modules for ``poke_gym.belief.filter``).
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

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
