"""Numba kernels over the flat arrays of a compiled SPN (no Python objects inside).

- :mod:`.scaled`: fast float32 scaled linear-domain upward pass (default);
- :mod:`.flow`: backward pass on the scaled upward pass (derivatives, soft-EM counts,
  leaf responsibilities);
- :mod:`.walk`: the one top-down walk (argmax or drawn child) for MPE, hard EM, sampling;
- :mod:`.downward`: MPE / hard-EM selection (upward with argmax, then the walk);
- :mod:`.logspace`: float64 log-space reference (upward, backward, sampling upward);
- :mod:`.nodes`: log values of selected nodes.
"""
