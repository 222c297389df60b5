"""spnkit_dgsm: Deep Generative Spatial Models for mobile robots, built on spnkit."""

__version__ = "0.1.0"
