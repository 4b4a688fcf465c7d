"""Files in and out: data tables (CSV, Parquet) and model configurations (TOML)."""

from .config import ModelConfig, load_config
from .tables import read_table

__all__ = ["ModelConfig", "load_config", "read_table"]
