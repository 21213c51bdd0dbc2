"""The oscilloscope driver through the scope twin: units, overload, phase lock, ring-downs.

Expected values come from the lab's own physics (its transfer functions, the bar's f₀ and Q₀),
not from the scope's code.
"""

import numpy as np
import pytest

from instruments import InfiniiVisionScope, InstrumentError, SignalGenerator, load_station
from instruments.infiniivision import INPUT_RANGES
from instruments.station_file import ScopeSensor
from simulators import open_rig

FS, N = 51200.0, 8192


@pytest.fixture
def rig():
    with open_rig("empty", seed=1, noise=False) as r:
        yield r


@pytest.fixture
def gen(rig):
    with SignalGenerator(rig.resource_manager, rig.addresses["generator"]) as g:
        yield g


@pytest.fixture
def scope(rig):
    with InfiniiVisionScope(rig.resource_manager, rig.addresses["scope"],
                            timeout_ms=500) as s:
        s.sample_rate, s.record_length, s.trigger_source = FS, N, "SYNC"
        yield s


def phasor(t, x, f):
    """X of x = Re[X e^(−iωt)] over whole cycles."""
    return 2 * np.mean(x * np.exp(2j * np.pi * f * t))


def test_force_in_newtons_is_the_labs_force_at_the_drive_phase(rig, gen, scope):
    f = 100.0                                          # 16 whole cycles in the record
    gen.channel(1).configure(frequency=f, amplitude=1.0, output=True)
    for ch in scope.channels.values():
        ch.range = 8.0
    scope.channels["force"].range = 2.0
    rec = scope.acquire(["force", "accel_a"])
    # SYNC rises at the drive's phase 0, so the record's t = 0 is at t = k/f: the phasor is
    # the lab's, 0.5j Vpp × (force per volt) in the paper's e^(−iωt) convention
    want = 0.5j * 1.0 * rig.lab.cup_response(2 * np.pi * f)[0]
    got = phasor(rec.t, rec.data["force"], f)
    assert abs(got - want) / abs(want) < 2e-3
    assert rec.units == {"force": "N", "accel_a": "m/s^2"}
    assert rec.sample_rate == pytest.approx(FS) and rec.t.size == N
    assert rec.overload == {"force": False, "accel_a": False}
    again = scope.acquire(["force"])
    assert abs(np.angle(phasor(again.t, again.data["force"], f) / got)) < 1e-3
    gen.check_errors()
    scope.check_errors()


def test_overload_is_clipping_at_the_screen_edge(gen, scope):
    gen.channel(1).configure(frequency=200.0, amplitude=2.0, output=True)
    scope.channels["force"].range = 0.004              # 1 mV/div: far too small
    rec = scope.acquire(["force"])
    assert rec.overload["force"] is True
    top = 0.004 / scope.channels["force"].sensitivity
    assert np.max(np.abs(rec.data["force"])) <= top * (1 + 1e-6)
    scope.channels["force"].range = 8.0
    assert scope.acquire(["force"]).overload["force"] is False


def test_no_sync_no_record(rig, gen, scope):
    gen.channel(1).output = False                       # SYNC follows channel 1: silent
    t0 = rig.clock.time()
    with pytest.raises(InstrumentError, match="no trigger"):
        scope.acquire(["force"])
    assert rig.clock.time() - t0 > 0.5                  # the wait was spent (virtually)


def test_ringdown_is_a_burst_with_the_scope_delayed_to_its_end(rig, gen, scope):
    f0, q0 = 3014.0, 1004.0
    alpha0 = np.pi * f0 / q0                            # ≈ 9.43 neper/s
    cycles = int(6 * q0 / np.pi)                        # 6 time constants: steady state
    bar = gen.channel(2)
    bar.configure(frequency=f0, amplitude=1.0, output=True)
    gen.write("OUTP:SYNC:SOUR CH2")
    bar.configure_burst(cycles, mode="TRIGGERED", trigger="BUS")
    scope.channels["accel_bar"].range = 8.0
    scope.record_length = 25600                         # 0.5 s of free decay
    scope.trigger_delay = cycles / f0                   # from the burst's start to its end
    scope.arm()
    gen.trigger()                                       # *TRG: the burst starts
    rec = scope.fetch(["accel_bar"])
    x, t = rec.data["accel_bar"], rec.t
    assert t[0] == pytest.approx(cycles / f0)
    win = 1024
    amp = [abs(phasor(t[k:k + win], x[k:k + win], f0)) for k in range(0, x.size - win + 1, win)]
    mid = [t[k:k + win].mean() for k in range(0, x.size - win + 1, win)]
    slope = np.polyfit(mid, np.log(amp), 1)[0]
    assert abs(-slope - alpha0) / alpha0 < 0.02
    assert not rec.overload["accel_bar"]
    gen.check_errors()


def test_bad_settings_raise_before_io(scope):
    with pytest.raises(ValueError, match="`range`"):
        scope.channels["force"].range = 0.3
    with pytest.raises(ValueError, match="`record_length`"):
        scope.record_length = 10
    with pytest.raises(ValueError, match="`trigger_source`"):
        scope.trigger_source = "OOFF"
    with pytest.raises(ValueError, match="`channels`"):
        scope.fetch(["drive"])
    assert 0.4 in INPUT_RANGES and 20.0 in INPUT_RANGES


def test_station_file_sets_units_and_reaches_the_snapshot(rig, tmp_path):
    path = tmp_path / "station.toml"
    path.write_text('[generator]\naddress = "G"\n[scope]\naddress = "S"\n'
                    '[sensors.force]\ninput = 1\nsensitivity_mV = 11.24\nunits = "N"\n'
                    'conditioner_gain = 10.0\n')
    station = load_station(path)
    assert station.sensors["force"] == ScopeSensor(1, 11.24e-3, "N", 10.0)
    with InfiniiVisionScope(rig.resource_manager, rig.addresses["scope"],
                            sensors=station.sensors) as s:
        assert s.channels["force"].sensitivity == pytest.approx(0.1124)
        snap = s.snapshot()
    assert snap["channels"]["force"]["conditioner_gain"] == 10.0
    assert snap["channels"]["force"]["sensitivity_V_per_unit"] == pytest.approx(11.24e-3)
    for text, match in (("[scope]\naddress = 'S'\n", r"\[generator\] needs an `address`"),
                        ('[generator]\naddress="G"\n[scope]\naddress="S"\n'
                         '[sensors.f]\ninput = 7\nsensitivity_mV = 1\nunits = "N"\n',
                         "scope input 1 to 4"),
                        ("not toml ==", "not valid TOML")):
        path.write_text(text)
        with pytest.raises(ValueError, match=match):
            load_station(path)


def test_the_packaged_station_file_is_the_virtual_rigs_wiring():
    from pathlib import Path

    station = load_station(Path(__file__).parents[2] / "stations" / "virtual.toml")
    with open_rig("empty", noise=False) as rig:
        assert (station.generator, station.scope) == (rig.addresses["generator"],
                                                      rig.addresses["scope"])
        wiring = rig.instrument("scope").twin.wiring
    for name, sensor in station.sensors.items():
        assert wiring[sensor.input] == (name, sensor.gain)


def test_injected_overload_reaches_the_scope_record(rig, scope):
    rig.faults.inject("overload", instrument="scope", channel="force")
    scope.trigger_source = "IMMEDIATE"                  # no drive, no SYNC: auto sweep
    rec = scope.acquire(["force", "accel_a"])
    assert rec.overload == {"force": True, "accel_a": False}
