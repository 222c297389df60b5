"""The simulated office building (kept importable here; the code is in :mod:`.sim`).

Each floor is a long corridor of varying width with rooms on both sides (small
and large offices, novel-kind rooms, closed filler rooms, side corridors and
alcoves), explored by a robot with a noisy 180-degree laser; see :mod:`.sim`.
"""

from .sim import *  # noqa: F403  (the same public names as before the split)
from .sim import __all__  # noqa: F401
