"""Small plugin objects for the plugin tests."""

import spnkit.builtins
from spnkit import hookimpl
from spnkit.plugins import make_registry


def registry(*plugins, on_conflict="raise"):
    """A registry with the built-ins and the given (name, plugin) pairs, no entry points."""
    return make_registry([("builtins", spnkit.builtins), *plugins], load_entry_points=False,
                         on_conflict=on_conflict)


class GeneratorPlugin:
    """Registers a generator named ``name``."""

    def __init__(self, name="chain"):
        self.name = name

    @hookimpl
    def spnkit_register_generators(self, register):
        from spnkit.generators import generate_naive_bayes

        register(self.name, generate_naive_bayes, description="test generator")


class BrokenPlugin:
    """Raises inside a registration hook after registering a leaf kind."""

    @hookimpl
    def spnkit_register_leaf_kinds(self, register):
        from spnkit import Indicator

        register("half_registered", Indicator)

    @hookimpl
    def spnkit_register_generators(self, register):
        raise RuntimeError("boom")
