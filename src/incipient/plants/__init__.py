"""Plants that generate data with known faults."""

from .hammerstein import HammersteinPlant, PlantResponse
from .two_tank import TwoTankPlant

__all__ = ["HammersteinPlant", "PlantResponse", "TwoTankPlant"]
