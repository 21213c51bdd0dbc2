"""pyvisa drivers for the rig's instruments; they would run real instruments unchanged."""

from .acquisition import DEFAULT_SENSORS, Acquisition, AcquisitionChannel, Record, SensorConfig
from .base import Channel, Instrument, InstrumentError, InstrumentIOError, OneOf, Range, Setting
from .generator import GeneratorChannel, SignalGenerator
from .multimeter import Hygrometer, Multimeter, TransmitterScaling

__all__ = [
    "DEFAULT_SENSORS",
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
