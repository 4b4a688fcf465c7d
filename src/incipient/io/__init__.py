"""Files in and out: data tables (CSV, Parquet) and model configurations (TOML).

Names are imported on first use: reading a table does not load the configuration schema (pydantic) or
the models."""

from .._lazy import lazy_names

_LAZY = {"ModelConfig": ".config", "load_config": ".config", "read_table": ".tables"}

__all__ = sorted(_LAZY)

__getattr__, __dir__ = lazy_names(__name__, _LAZY)
