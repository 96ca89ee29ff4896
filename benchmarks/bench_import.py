"""What loading gymnasium costs next to loading the maths, in one run.

Usage::

    python -m benchmarks.bench_import [--repeats 5]

Each figure is measured in a fresh interpreter (``-c``), ``--repeats`` times, median shown:
the time and module count of importing the filter (``poke_gym.belief.filter``, which loads
the maths' dependencies: numpy, scipy, numba, piqp) with gymnasium replaced by a stand-in,
then what importing gymnasium's registration (what ``poke_gym/__init__.py`` imports) adds
on top of it, and whether mujoco or torch were loaded (never). The ratio (gymnasium over
the maths) is the figure the import rule rests on (tests/test_boundaries.py): importing
``poke_gym`` registers the env with gymnasium, so the maths load gymnasium, and this says
what that costs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

_PROBE = """
import json, sys, time, types
# stand-ins for the two names poke_gym/__init__.py takes from gymnasium, so that the maths
# are timed without it
stub = types.ModuleType("gymnasium.envs.registration")
stub.register = lambda **kw: None
stub.WrapperSpec = lambda *a: None
for name in ("gymnasium", "gymnasium.envs"):
    sys.modules[name] = types.ModuleType(name)
sys.modules["gymnasium.envs.registration"] = stub
t0 = time.perf_counter()
import poke_gym.belief.filter
t1 = time.perf_counter()
for name in ("gymnasium", "gymnasium.envs", "gymnasium.envs.registration"):
    del sys.modules[name]
n1 = len(sys.modules)
before = set(sys.modules)
t2 = time.perf_counter()
import gymnasium.envs.registration
t3 = time.perf_counter()
added = sorted({m.split('.')[0] for m in set(sys.modules) - before})
print(json.dumps({"maths_s": t1 - t0, "maths_modules": n1, "gym_s": t3 - t2,
                  "gym_modules": len(set(sys.modules) - before), "gym_roots": added,
                  "mujoco": "mujoco" in sys.modules, "torch": "torch" in sys.modules}))
"""


def measure(repeats: int) -> list[dict]:
    """``repeats`` fresh-interpreter measurements (see the module docstring)."""
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                             check=True)
        runs.append(json.loads(out.stdout))
    return runs


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    runs = measure(args.repeats)

    def med(key: str) -> float:
        vals = sorted(r[key] for r in runs)
        return float(vals[len(vals) // 2])

    print(f"maths without gymnasium (poke_gym.belief.filter): {1e3 * med('maths_s'):.0f} ms, "
          f"{med('maths_modules'):.0f} modules")
    print(f"gymnasium on top: {1e3 * med('gym_s'):.0f} ms, {med('gym_modules'):.0f} modules "
          f"({', '.join(runs[0]['gym_roots'])})")
    print(f"ratio gymnasium / maths: {med('gym_s') / med('maths_s'):.3f}; mujoco loaded: "
          f"{any(r['mujoco'] for r in runs)}, torch loaded: {any(r['torch'] for r in runs)}")


if __name__ == "__main__":
    main()
