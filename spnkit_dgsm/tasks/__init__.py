"""DGSM tasks: the four queries of the paper (plus baselines), each a registered plugin task.

Each task is a plain function over a trained :class:`spnkit_dgsm.DGSM` returning a
dict of arrays/numbers; :mod:`spnkit_dgsm.tasks.plugin` registers them with spnkit's
task hook so they run from Python and from ``spnkit-dgsm task NAME``.
"""

from .queries import classify, complete, generate, novelty

__all__ = ["classify", "complete", "generate", "novelty"]
