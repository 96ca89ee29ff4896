"""The bounded particle filter's file format: one ``.npz``, written atomically.

Arrays: the particle coordinates ``z``, the SMC log-weights ``logw``, the per-observation
log-likelihoods ``per_obs``, the warm-start sets ``active``, the box prior, the kernel's state,
the rule's state (``rule__<name>``) and every stored observation's arrays
(``obs<t>__<field>``); ``meta`` is a JSON string with the rule's name and options, the
maintenance options, the RNG state, the diagnostics and the observations' motion cases,
times, widening (``twist_sigmas``, ``friction_tolerance``) and outlier caps (``d2_cap``; a
file without them loads with inf), as float hex (exact). A loaded filter continues bit-identically
(:func:`load_filter`).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.filter_options import check_options
from poke_gym.belief.hull_generators import hull_generators
from poke_gym.belief.observation import ARRAY_FIELDS, Observation
from poke_gym.belief.particles import N_PARAMS, Prior
from poke_gym.belief.rules import make_rule
from poke_gym.belief.smc import RandomWalkKernel

if TYPE_CHECKING:
    from poke_gym.belief.filter import BoundedParticleFilter

__all__ = ["atomic_write", "load_filter", "save_filter"]


def atomic_write(path: str | PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same directory and
    ``os.replace`` (a reader never sees a half-written file; on failure nothing changes)."""
    target = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(target))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".belief-", suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_filter(filt: BoundedParticleFilter, path: str | PathLike[str]) -> None:
    """Write the whole belief of ``filt`` (see the module docstring) to ``path``."""
    arrays: dict[str, NDArray[Any]] = {
        "z": filt._z, "logw": filt._logw, "per_obs": filt._per_obs,
        "active": filt._warm_sets(),
        "com_lo": filt.prior.com_box[0], "com_hi": filt.prior.com_box[1],
        "mass": np.array(filt.prior.mass), "mu": np.array(filt.prior.mu),
        "min_extent": np.array(filt.prior.min_extent),
        "kernel": np.array([filt._kernel.scale, filt._kernel.last_acceptance]),
        "kernel_floor": filt._kernel.floor,
    }
    meta = {
        "rule": filt.rule_name, "rule_options": filt.rule_options, "options": filt.options,
        "rng": filt.rng.bit_generator.state, "stats": filt._stats,
        "degenerate": filt.degenerate, "has_com_inside": filt.prior.com_inside is not None,
        "n_history": len(filt._history),
        "motions": [o.motion for o in filt._history],
        "times": [float(o.time).hex() for o in filt._history],
        "widening": [[float(o.twist_sigmas).hex(), float(o.friction_tolerance).hex()]
                     for o in filt._history],
        "d2_caps": [float(o.d2_cap).hex() for o in filt._history],
    }
    arrays["meta"] = np.array(json.dumps(meta))
    for key, val in filt._rule.state_dict().items():
        arrays[f"rule__{key}"] = np.asarray(val)
    for key, val in filt._profile.state_dict().items():
        arrays[f"profile__{key}"] = np.asarray(val)
    for t, obs in enumerate(filt._history):
        for name in ARRAY_FIELDS:
            arrays[f"obs{t}__{name}"] = getattr(obs, name)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write(path, buf.getvalue())


def load_filter(cls: type[BoundedParticleFilter], path: str | PathLike[str],
                prior: Prior | None = None) -> BoundedParticleFilter:
    """Read what :func:`save_filter` wrote.

    Parameters
    ----------
    cls : the filter class.
    path : the file.
    prior : required if the saved prior had a ``com_inside`` callable (it is used instead
        of the stored box prior), otherwise optional and ignored.

    Raises
    ------
    ValueError
        If the prior is needed and missing, or the arrays are inconsistent or not finite.
    """
    with np.load(os.fspath(path), allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    if meta["has_com_inside"]:
        if prior is None:
            raise ValueError("load: the saved prior had com_inside; pass prior=")
    else:
        prior = Prior(com_box=(arrays["com_lo"], arrays["com_hi"]),
                      mass=tuple(arrays["mass"]), mu=tuple(arrays["mu"]),
                      min_extent=float(arrays["min_extent"]))
    state = meta["rng"]
    rng = np.random.Generator(getattr(np.random, state["bit_generator"])())
    rng.bit_generator.state = state
    z, n_hist = arrays["z"], int(meta["n_history"])
    _check_loaded(z, arrays["logw"], arrays["per_obs"], n_hist)
    caps = meta.get("d2_caps", [float("inf").hex()] * n_hist)  # (a file without caps: none)
    f = cls.__new__(cls)
    f.prior, f.rng = prior, rng
    f.rule_name, f.rule_options = meta["rule"], meta["rule_options"]
    f.options = check_options(meta["options"])
    f._rule = make_rule(f.rule_name, **f.rule_options)
    f._n = z.shape[0]
    f._support = prior.support()
    f._length = float(np.linalg.norm(prior.half_width))
    k = arrays["kernel"]
    f._kernel = RandomWalkKernel(scale=float(k[0]), floor=arrays["kernel_floor"])
    f._kernel.last_acceptance = float(k[1])
    f._z, f._logw, f._per_obs = z, arrays["logw"], arrays["per_obs"]
    f._active = np.asarray(arrays["active"], dtype=np.int16)
    f._lp_cache = None
    f._history = [Observation(**{name: arrays[f"obs{t}__{name}"] for name in ARRAY_FIELDS},
                              motion=meta["motions"][t], time=float.fromhex(meta["times"][t]),
                              twist_sigmas=float.fromhex(meta["widening"][t][0]),
                              friction_tolerance=float.fromhex(meta["widening"][t][1]),
                              d2_cap=float.fromhex(caps[t]))
                  for t in range(n_hist)]
    res = int(f.options["hull_resolution"])
    f._gens = [hull_generators(o, resolution=res) for o in f._history]
    if f._rule.needs_evidence:
        f._rule.reset(f._n)
    f._rule.load_state_dict({key[6:]: v for key, v in arrays.items()
                             if key.startswith("rule__")})
    f._stats = {k2: float(v) for k2, v in meta["stats"].items()}
    f.degenerate = bool(meta["degenerate"])
    f._profile = f._new_profile(0)  # (its generators' states are restored below)
    f._profile.load_state_dict({key[9:]: v for key, v in arrays.items()
                                if key.startswith("profile__")})
    f._belief = None
    return f


def _check_loaded(z: NDArray[Any], logw: NDArray[Any], per_obs: NDArray[Any], t: int) -> None:
    """Reject a saved belief whose arrays are inconsistent or not finite (no NaN enters)."""
    n = z.shape[0] if z.ndim == 2 else -1
    if z.ndim != 2 or z.shape[1] != N_PARAMS or logw.shape != (n,) or per_obs.shape != (n, t):
        raise ValueError(f"load: inconsistent belief arrays (z {z.shape}, logw {logw.shape}, "
                         f"per_obs {per_obs.shape}, {t} observations)")
    for name, a in (("z", z), ("logw", logw), ("per_obs", per_obs)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"load: {name} contains NaN or inf")
