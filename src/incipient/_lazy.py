"""Names of a package imported on first use (PEP 562), so that a command loads only what it needs."""

import importlib

__all__ = ["lazy_names"]


def lazy_names(package, table):
    """``(__getattr__, __dir__)`` for ``package`` whose ``table`` maps each name to the submodule
    (relative, e.g. ``".config"``) that defines it; a name is imported, and cached, when first used."""
    import sys

    def __getattr__(name):
        if name in table:
            value = getattr(importlib.import_module(table[name], package), name)
            setattr(sys.modules[package], name, value)
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(table)

    return __getattr__, __dir__
