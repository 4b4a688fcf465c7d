"""Plants that generate data with known faults."""

from .hammerstein import HammersteinPlant, PlantResponse

__all__ = ["HammersteinPlant", "PlantResponse"]
