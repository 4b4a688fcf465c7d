"""Files in and out: data tables (CSV, Parquet) and model configurations (TOML).

Names are imported on first use: reading a table does not load the configuration schema (pydantic) or
the models."""

_LAZY = {"ModelConfig": ".config", "load_config": ".config", "read_table": ".tables"}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'incipient.io' has no attribute {name!r}")
