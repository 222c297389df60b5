"""spnkit_dgsm: Deep Generative Spatial Models for mobile robots, built on spnkit.

``DGSM`` is the estimator (fit / predict / predict_proba / score_samples / complete /
generate / save / load); :mod:`spnkit_dgsm.data` holds the simulated building and
the real-robot loaders; the tasks and baselines register through spnkit's plugin
hooks.
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    # lazy, so that `import spnkit_dgsm.data` does not compile the SPN machinery
    if name == "DGSM":
        from .model import DGSM

        return DGSM
    if name == "PlaceTracker":
        from .online import PlaceTracker

        return PlaceTracker
    raise AttributeError(f"module 'spnkit_dgsm' has no attribute {name!r}")


__all__ = ["DGSM", "PlaceTracker"]
