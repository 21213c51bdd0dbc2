"""pyvisa drivers for the rig's instruments; they would run real instruments unchanged."""

from .acquisition import DEFAULT_SENSORS, Acquisition, AcquisitionChannel, SensorConfig
from .base import Channel, Instrument, InstrumentError, InstrumentIOError, OneOf, Range, Setting
from .generator import GeneratorChannel, SignalGenerator
from .infiniivision import InfiniiVisionScope, ScopeChannel
from .multimeter import Hygrometer, Multimeter, TransmitterScaling
from .recorder import Record, Recorder
from .station_file import DEFAULT_SCOPE_SENSORS, ScopeSensor, StationFile, load_station

__all__ = [
    "DEFAULT_SCOPE_SENSORS",
    "DEFAULT_SENSORS",
    "InfiniiVisionScope",
    "Recorder",
    "ScopeChannel",
    "ScopeSensor",
    "StationFile",
    "load_station",
    "Acquisition",
    "AcquisitionChannel",
    "Channel",
    "GeneratorChannel",
    "Hygrometer",
    "Instrument",
    "InstrumentError",
    "InstrumentIOError",
    "Multimeter",
    "OneOf",
    "Range",
    "Record",
    "SensorConfig",
    "Setting",
    "SignalGenerator",
    "TransmitterScaling",
]
