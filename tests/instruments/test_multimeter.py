"""Multimeter and Hygrometer on the virtual rig, through pyvisa: command/response pairs per
setting, range ends, bad input before any I/O, and the glove box's humidity read back through
the transmitter's 0–1 V outputs against Greenspan's table."""

import pytest

from analysis.salts import saturated_salt_humidity
from instruments import Hygrometer, InstrumentError, Multimeter, TransmitterScaling
from simulators import open_rig
from simulators.glovebox import HOUR


class Transcript:
    """Commands `role` received since creation or `mark()`, with the replies (str or None)."""

    def __init__(self, rig, role):
        self._log = rig.transcript(role)
        self.mark()

    def mark(self):
        self._start = len(self._log)

    def __call__(self):
        return [(c, None if r is None else r.decode()) for c, r in self._log[self._start:]]


@pytest.fixture
def rig():
    with open_rig("empty", seed=0, noise=False) as r:
        yield r


@pytest.fixture
def dmm(rig):
    d = Multimeter(rig.resource_manager, rig.addresses["dmm_humidity"], timeout_ms=500)
    yield d
    d.close()


@pytest.mark.parametrize(("name", "value", "command", "reply"), [
    ("nplc", 10.0, "SENS:VOLT:DC:NPLC 10.0", "+1.00000000E+01"),
    ("nplc", 0.001, "SENS:VOLT:DC:NPLC 0.001", "+1.00000000E-03"),   # range ends
    ("nplc", 100.0, "SENS:VOLT:DC:NPLC 100.0", "+1.00000000E+02"),
    ("range", 1.0, "SENS:VOLT:DC:RANG 1.0", "+1.00000000E+00"),
    ("range", 1000.0, "SENS:VOLT:DC:RANG 1000.0", "+1.00000000E+03"),
    ("autorange", False, "SENS:VOLT:DC:RANG:AUTO 0", "0"),
    ("autorange", True, "SENS:VOLT:DC:RANG:AUTO 1", "1"),
])
def test_setting_protocol(rig, dmm, name, value, command, reply):
    log = Transcript(rig, "dmm_humidity")
    setattr(dmm, name, value)
    assert log() == [(command, None)]
    log.mark()
    assert getattr(dmm, name) == value
    assert log() == [(dmm.settings()[name].get_cmd, reply)]
    dmm.check_errors()


def test_identity_configure_read_measure(rig, dmm):
    assert dmm.idn.startswith("Keysight Technologies,34465A,")
    log = Transcript(rig, "dmm_humidity")
    dmm.configure_dc_voltage(1.0)
    assert dmm.query("CONF?") == '"VOLT +1.00000000E+00,+1.00000000E-07"'
    t0 = rig.clock.time()
    v = dmm.read()
    assert rig.clock.time() - t0 == pytest.approx(10 / 60)   # 10 PLC at 60 Hz
    # the room outside a box: 40 %RH on a 0–100 % / 0–1 V output
    assert v == pytest.approx(0.40, abs=1e-7)
    assert dmm.measure_dc_voltage() == pytest.approx(0.40, abs=1e-6)
    assert [c for c, _ in log()] == ["CONF:VOLT:DC 1.0", "CONF?", "READ?", "MEAS:VOLT:DC?"]
    dmm.check_errors()


def test_bad_input_before_io(rig, dmm):
    log = Transcript(rig, "dmm_humidity")
    with pytest.raises(ValueError, match=r"`nplc` = 3.0 PLC is not allowed"):
        dmm.nplc = 3.0
    with pytest.raises(ValueError, match="`range_v`"):
        dmm.configure_dc_voltage(2.0)
    assert log() == []
    with pytest.raises(ValueError, match="`humidity_percent`"):
        TransmitterScaling(humidity_percent=(0, 0))


def test_instrument_errors_and_overload(rig, dmm):
    dmm.write("CONF:VOLT:DC 5000")
    with pytest.raises(InstrumentError, match="-222"):
        dmm.check_errors()
    dmm.configure_dc_voltage(0.1)           # 0.4 V on the 0.1 V range: overload
    with pytest.raises(InstrumentError, match="overload"):
        dmm.read()
    dmm.write("VOLT:FOO 1")
    with pytest.raises(InstrumentError, match="-113"):
        dmm.check_errors()


@pytest.mark.parametrize(("hour", "salt"), [(39.0, "K2CO3"), (79.0, "NaCl"), (104.0, "KNO3")])
def test_hygrometer_reads_the_glove_box(hour, salt):
    """The box over each salt settles at its Greenspan humidity moved ≈ 6 % toward the room's
    (the leak): H∞ = (H_s/τ_s + H_room/τ_leak)/(1/τ_s + 1/τ_leak), within the DMM's 0.1 ppm."""
    with open_rig("granular", seed=0, noise=False, glovebox="paper") as rig:
        box = rig.lab.environment.box
        hyg = Hygrometer(Multimeter(rig.resource_manager, rig.addresses["dmm_humidity"]),
                         Multimeter(rig.resource_manager, rig.addresses["dmm_temperature"]))
        hyg.configure()
        rig.clock.sleep(hour * HOUR)
        h, t = hyg.read()
        hs = saturated_salt_humidity(salt, 26.5)          # Greenspan (1977)
        gs, gl = 1 / box.tau_source_s, 1 / box.tau_leak_s
        assert h == pytest.approx((hs * gs + 0.40 * gl) / (gs + gl), abs=2e-4)
        assert t == pytest.approx(26.5, abs=1e-4)
        assert set(hyg.snapshot()) == {"humidity_dmm", "temperature_dmm", "scaling"}
        hyg.close()
