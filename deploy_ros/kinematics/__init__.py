"""Kinematic model of the structure: half-strip phases (strip), constraint equations and a
Newton solver on them (constraints), multi-square modules under a release scheme (module), and
the structure parameter files that describe them (structure_file)."""
