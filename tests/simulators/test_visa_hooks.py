"""One test per private pyvisa-sim / pyvisa name the glue relies on.

If an upgrade inside ``pyvisa-sim>=0.6,<0.8`` (or pyvisa) moves one of these, the failing test
names the hook to adapt in ``simulators/visa_library.py``.
"""

from importlib.metadata import version

import pyvisa
from pyvisa import constants
from pyvisa.highlevel import VisaLibraryBase
from pyvisa_sim.devices import Devices
from pyvisa_sim.highlevel import SimVisaLibrary

from simulators.lab import Lab
from simulators.visa_library import RigVisaLibrary


def test_pinned_versions():
    major, minor = (int(v) for v in version("pyvisa-sim").split(".")[:2])
    assert (0, 6) <= (major, minor) < (0, 8)


def test_devices_add_device_sets_resource_name():
    class Twin:
        resource_name = None

    devices, twin = Devices(), Twin()
    devices.add_device("TCPIP0::x::inst0::INSTR", twin)
    assert twin.resource_name == "TCPIP0::x::inst0::INSTR"
    assert devices["TCPIP0::x::inst0::INSTR"] is twin
    assert devices.list_resources() == ("TCPIP0::x::inst0::INSTR",)


def test_library_registry_and_init():
    assert hasattr(VisaLibraryBase, "_registry")
    lib = RigVisaLibrary.create(Lab(noise=False))
    assert (RigVisaLibrary, lib.library_path) in VisaLibraryBase._registry
    lib.release()
    assert (RigVisaLibrary, lib.library_path) not in VisaLibraryBase._registry
    assert issubclass(RigVisaLibrary, SimVisaLibrary)
    for name in ("_init", "read", "write", "close", "open"):
        assert hasattr(SimVisaLibrary, name)


def test_session_attrs_and_clear():
    lib = RigVisaLibrary.create(Lab(noise=False))
    rm = pyvisa.ResourceManager(lib)
    try:
        res = rm.open_resource(lib.addresses()["generator"], read_termination="\n",
                               write_termination="\n")
        sess = lib.sessions[res.session]
        assert sess.attrs[constants.ResourceAttribute.resource_name] == \
            lib.addresses()["generator"]
        res.timeout = 123
        assert sess.get_attribute(constants.ResourceAttribute.timeout_value)[0] == 123
        res.write("*IDN?")
        res.clear()                           # viClear drops the unread reply
        assert res.query("*OPC?") == "1"
        assert res.query("SYST:ERR?") == '+0,"No error"'   # no "Query INTERRUPTED"
    finally:
        rm.close()
        lib.release()
