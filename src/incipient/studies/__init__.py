"""Studies that run the whole user path (fit from files, estimate from files) on the validation plants."""

from .validation import ValidationResult, ValidationSettings, run_validation

__all__ = ["ValidationResult", "ValidationSettings", "run_validation"]
