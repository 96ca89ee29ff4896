"""The env card's tables, rendered from the code they describe.

The observation table comes from :data:`poke_gym.envs.summary.LAYOUT` and the arguments
table from the fields of :class:`poke_gym.envs.config.EnvConfig`; the env's docstring and
docs/env.md hold them verbatim, and tests/test_envs_card.py checks that they agree, so they
cannot drift. ``python -m poke_gym.envs.card`` prints both (to paste after a change).
"""

from __future__ import annotations

from dataclasses import MISSING, fields, is_dataclass

from poke_gym.envs.config import EnvConfig
from poke_gym.envs.summary import LAYOUT, OBS_SLICES


def observation_table() -> str:
    """Markdown table of the observation: index range, meaning, units (one row a block)."""
    rows = ["| index | meaning | units |", "|---|---|---|"]
    for b in LAYOUT:
        sl = OBS_SLICES[b.name]
        index = f"{sl.start}" if b.size == 1 else f"{sl.start}:{sl.stop}"
        rows.append(f"| {index} | {b.meaning} | {b.units} |")
    return "\n".join(rows)


def arguments_table() -> str:
    """Markdown table of the env's keyword arguments: name, default, meaning."""
    rows = ["| argument | default | meaning |", "|---|---|---|"]
    for f in fields(EnvConfig):
        value = f.default if f.default is not MISSING else f.default_factory()  # type: ignore[misc]
        shown = f"{type(value).__name__}()" if is_dataclass(value) else repr(value)
        rows.append(f"| `{f.name}` | `{shown}` | {f.metadata['doc']} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(observation_table())
    print()
    print(arguments_table())
