"""The belief: a bounded particle filter over the object's 11 parameters.

The parts, each importing only those above it:

- data: :mod:`~poke_gym.belief.observation` (one instant of sensor data),
  :mod:`~poke_gym.belief.particles` (coordinates and the prior);
- :mod:`poke_gym.belief.nearest`: the nearest-point solvers (distance of a wrench to a hull or
  a cone; compiled kernels, piqp / NNLS fallbacks); :mod:`poke_gym.belief.likelihood` names
  its public functions;
- :mod:`poke_gym.belief.credal`: the credal algebra of probability intervals;
- evidence: :mod:`~poke_gym.belief.evidence_jit` (its compiled kernels),
  :mod:`~poke_gym.belief.wrench_gaussian`, :mod:`~poke_gym.belief.hull_generators`,
  :mod:`~poke_gym.belief.evidence` (what one observation says about each particle);
- :mod:`~poke_gym.belief.smc` (weights, resampling, the random-walk kernel) and
  :mod:`~poke_gym.belief.state` (a belief snapshot and the one place intervals are computed);
- :mod:`poke_gym.belief.rules`: the update-rule protocol, the rules and their registry;
- the filter core: :mod:`~poke_gym.belief.filter_options`,
  :mod:`~poke_gym.belief.maintenance` (tempering and moves),
  :mod:`~poke_gym.belief.persistence` (the file format) and
  :mod:`~poke_gym.belief.filter` (:class:`~poke_gym.belief.filter.BoundedParticleFilter`).
"""
