"""The cooling-coil subsystem of an air-handling unit (paper §3.1, Fig. 7): our open simulator.

Components in :mod:`.valve`, :mod:`.actuator`, :mod:`.coil`, :mod:`.sensor` and :mod:`.controller` (PI),
nine designs in :mod:`.designs`, faults with ground truth in :mod:`.faults`, the closed loop in
:mod:`.subsystem`; equations in ``incipient.kernels.coil``.  The model, its sources and what it leaves out:
``docs/coil-model.md``.
"""

from .actuator import Actuator
from .coil import Coil
from .controller import PIController
from .sensor import TemperatureSensor
from .valve import MixingValve
from .designs import DESIGNS, CoilDesign, get_design
from .faults import ActuatorFault, CoilFaults, FoulingFault, SensorFault
from .inlet import InletConditions
from .record import CoilRecord, read_record
from .schedule import AirFlowSchedule, SetPointSchedule
from .subsystem import CoilState, CoolingCoilSubsystem

__all__ = ["Actuator", "Coil", "MixingValve", "PIController", "TemperatureSensor", "DESIGNS", "CoilDesign",
           "get_design", "ActuatorFault", "CoilFaults", "FoulingFault", "SensorFault", "InletConditions",
           "CoilRecord", "read_record", "SetPointSchedule", "AirFlowSchedule", "CoilState", "CoolingCoilSubsystem"]
