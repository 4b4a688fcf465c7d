"""Plants that generate data with known faults.

The validation plants (a heating zone, a pumped tank, a drifting room sensor, the coil in building
operation, a heating coil losing valve capacity) are listed by :mod:`incipient.plants.validation`; the coil scenario loads with its module.
"""

from .hammerstein import HammersteinPlant, PlantResponse
from .two_tank import TwoTankPlant
from .heating_zone import simulate_heating_zone
from .pumped_tank import simulate_pumped_tank
from .room_sensor import simulate_room_sensor
from .heating_coil_capacity import simulate_heating_coil_capacity

__all__ = ["HammersteinPlant", "PlantResponse", "TwoTankPlant", "simulate_heating_zone", "simulate_pumped_tank",
           "simulate_room_sensor", "simulate_heating_coil_capacity"]
