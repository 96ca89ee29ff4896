"""The env's keyword arguments as one frozen, validated record: :class:`EnvConfig`.

Each field is declared by :func:`setting` with its default, the check that validates (and
normalises) a given value, and a one-line description; the env card's Arguments table is
rendered from these (:func:`poke_gym.envs.card.arguments_table`). Adding a keyword argument
to the env is one field line here.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import numpy as np

from poke_gym.belief.filter_options import check_filter_options
from poke_gym.envs.experiment import ExperimentConfig
from poke_gym.envs.reward import check_reward, reward_weights
from poke_gym.sim import FAMILIES, SensorNoise

ENV_FILTER_OPTIONS: dict[str, Any] = {"hull_resolution": 12, "profile_iterations": 0}
"""The env's defaults over the filter's: 12-sided friction polygons (excess factor 3.5%
instead of 16's 2.0%, both supersets of the exact hull; no measurable width cost on 60
episodes, a step at 1024 particles ~5% cheaper); no edge search per observation: the env
searches its marginal intervals' edges once per experiment instead
(:data:`PROFILE_ITERATIONS_PER_STEP`)."""

PROFILE_ITERATIONS_PER_STEP: int = 1
"""Edge-search iterations (:meth:`BoundedParticleFilter.search_profile`) after each
experiment's observations are folded in: the edge points persist and improve from one
experiment to the next; their resolution margin covers what is not converged yet."""

RENDER_MODES: tuple[str, ...] = ("rgb_array",)
"""The render modes the env offers."""

Check = Callable[[str, Any], Any]
"""A field's check: ``check(name, value)`` returns the normalised value or raises
``ValueError`` naming ``name``."""


def _bad(name: str, what: str, value: object) -> ValueError:
    return ValueError(f"UnknownObjectPoke: {name} must be {what}, got {value!r}")


def setting(default: Any = MISSING, *, check: Check, doc: str,
            factory: Callable[[], Any] | None = None) -> Any:
    """Declare one field of :class:`EnvConfig`.

    Parameters
    ----------
    default : the default value (hashable; use ``factory`` otherwise).
    check : validates and normalises a value (see :data:`Check`).
    doc : one line for the env card's Arguments table.
    factory : builds the default (for a mutable default).
    """
    meta = {"check": check, "doc": doc}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


# ------------------------------------------------------------------ checks
def integer(least: int) -> Check:
    """An integer (a bool is not) >= ``least``."""
    def check(name: str, v: Any) -> int:
        if not isinstance(v, int | np.integer) or isinstance(v, bool | np.bool_) or v < least:
            raise _bad(name, f"an integer >= {least}", v)
        return int(v)
    return check


def number(least: float, strict: bool) -> Check:
    """A finite real number > ``least`` (``strict``) or >= ``least``."""
    def check(name: str, v: Any) -> float:
        try:
            x = float(v)
        except (TypeError, ValueError):
            x = float("nan")
        if isinstance(v, bool) or not np.isfinite(x) or x < least or (strict and x == least):
            raise _bad(name, f"a finite number {'>' if strict else '>='} {least:g}", v)
        return x
    return check


def level(name: str, v: Any) -> float:
    """A credibility level: a finite number in (0, 1)."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(v, bool) or not 0.0 < x < 1.0:
        raise _bad(name, "a level in (0, 1)", v)
    return x


def positive_range(name: str, v: Any) -> tuple[float, float]:
    """A ``(lo, hi)`` pair with finite ``0 < lo < hi``."""
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise _bad(name, "a (lo, hi) pair", v) from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise _bad(name, "a pair with finite 0 < lo < hi", v)
    return lo, hi


def choice(options: tuple[str, ...]) -> Check:
    """None or one of ``options``."""
    def check(name: str, v: Any) -> str | None:
        if v is not None and v not in options:
            raise _bad(name, f"None or one of {options}", v)
        return v
    return check


def mjcf_source(name: str, v: Any) -> str | os.PathLike[str] | None:
    """None, MJCF text, or a path to an MJCF file (read by ``object_from_mjcf``)."""
    if v is not None and not isinstance(v, str | os.PathLike):
        raise _bad(name, "MJCF text (a <body> or a <mujoco> document), a path to one, or None",
                   type(v).__name__)
    return v


def sensor_noise(name: str, v: Any) -> SensorNoise:
    """A :class:`~poke_gym.sim.SensorNoise`, a dict of its fields, or None (the default)."""
    if v is None:
        return SensorNoise()
    if isinstance(v, Mapping):
        try:
            return SensorNoise(**v)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"UnknownObjectPoke: bad {name} settings ({exc})") from None
    if not isinstance(v, SensorNoise):
        raise _bad(name, "a SensorNoise, a dict of its fields or None", type(v).__name__)
    return v


def experiment_config(name: str, v: Any) -> ExperimentConfig:
    """An :class:`~poke_gym.envs.experiment.ExperimentConfig` or None (the default)."""
    if v is None:
        return ExperimentConfig()
    if not isinstance(v, ExperimentConfig):
        raise _bad(name, "an ExperimentConfig or None", type(v).__name__)
    return v


def filter_options(name: str, v: Any) -> dict[str, Any]:
    """The user's filter options merged over :data:`ENV_FILTER_OPTIONS`, checked by the
    filter's own ``check_filter_options`` (maintenance options, ``rule`` and ``rule_options``;
    a malformed option fails here, by its name)."""
    if v is not None and not isinstance(v, Mapping):
        raise _bad(name, "a dict of the filter's options or None", type(v).__name__)
    merged = {**ENV_FILTER_OPTIONS, **(v or {})}
    check_filter_options(merged)
    return merged


# ------------------------------------------------------------------ the record
@dataclass(frozen=True)
class EnvConfig:
    """The keyword arguments of ``UnknownObjectPoke-v0``, validated and normalised.

    Every field is checked when the record is made (a ``ValueError`` names the bad
    argument; an unknown keyword is a ``TypeError``); values are stored normalised (``noise``
    a ``SensorNoise``, ``filter_options`` merged over :data:`ENV_FILTER_OPTIONS`,
    ``experiment`` an ``ExperimentConfig``, ranges float pairs). A field's meaning is its
    ``doc`` (the env card's Arguments table).
    """

    object_mjcf: str | os.PathLike[str] | None = setting(
        None, check=mjcf_source,
        doc="the user's object: MJCF text (`<body>`, `<mujoco>`) or a file path")
    object_family: str | None = setting(
        None, check=choice(FAMILIES), doc=" ".join(f"`{f}`," for f in FAMILIES) + " None draws one")
    n_particles: int = setting(256, check=integer(16), doc="particles of the filter")
    budget: int = setting(20, check=integer(1), doc="experiments per episode (then truncated)")
    noise: SensorNoise = setting(check=sensor_noise, factory=SensorNoise,
                                 doc="tracker and tip noise (`SensorNoise` or a dict of it)")
    mass_range: tuple[float, float] = setting(
        (0.05, 5.0), check=positive_range, doc="the prior's mass range (lo, hi), kg")
    mu_range: tuple[float, float] = setting(
        (0.05, 1.2), check=positive_range, doc="the prior's table friction range (lo, hi)")
    width_tolerance: float = setting(
        0.05, check=number(0.0, strict=True), doc="terminated when every width ratio is below")
    geometry_weight: float = setting(
        1.0, check=number(0.0, strict=False), doc="weight of the geometry reward term")
    credal_level: float = setting(
        0.95, check=level, doc="level of the reported intervals (marginal; the reward's too)")
    reward: str = setting(
        "width", check=check_reward,
        doc="`\"width\"` (summed ratios) or `\"log_volume\"` (summed logs)")
    reward_parameters: tuple[tuple[str, float], ...] = setting(
        None, check=lambda name, v: reward_weights(v, name),
        doc="parameters scored: None (all), names or {name: weight}")
    filter_options: dict[str, Any] = setting(
        check=filter_options, factory=lambda: dict(ENV_FILTER_OPTIONS),
        doc="the filter's options")
    experiment: ExperimentConfig = setting(
        check=experiment_config, factory=ExperimentConfig,
        doc="settings of the sensor-to-belief glue")
    render_mode: str | None = setting(
        None, check=choice(RENDER_MODES), doc="`\"rgb_array\"` or None")

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, f.metadata["check"](f.name, getattr(self, f.name)))
