"""Exception types raised by spnkit (all subclass the builtin a user would expect)."""


class SpnkitError(Exception):
    """Base class of spnkit errors."""


class InvalidStructureError(SpnkitError, ValueError):
    """The network is not a valid SPN (names the node and the offending scopes)."""


class ModelFileError(SpnkitError, ValueError):
    """A model file is corrupt, truncated, foreign or of a newer format version."""


class ConfigError(SpnkitError, ValueError):
    """A structure config is wrong; the message starts with the key path."""


class PluginError(SpnkitError, RuntimeError):
    """A plugin failed or conflicts with another; the message names the plugin(s)."""


class OutputPathError(SpnkitError, OSError):
    """An output path cannot be written (a parent is a file, not writable, ...)."""
