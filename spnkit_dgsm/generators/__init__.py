"""spnkit_dgsm's structure generators (registered in :mod:`spnkit_dgsm.plugin`)."""

from .polar import POLAR_OPTIONS, adjacent_meeting_sizes, generate_polar

__all__ = ["POLAR_OPTIONS", "adjacent_meeting_sizes", "generate_polar"]
