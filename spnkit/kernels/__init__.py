"""Numba kernels over the flat arrays of a compiled SPN (no Python objects inside).

- :mod:`.scaled`: fast float32 scaled linear-domain upward pass (default);
- :mod:`.logspace`: float64 log-space reference, derivative pass, sampling;
- :mod:`.downward`: MPE / hard-EM selection (upward with argmax, downward walk).
"""
