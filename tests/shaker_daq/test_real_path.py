"""The real-instrument path (``--generator ADDR --scope ADDR [--station FILE.toml]``).

``Station.visa`` opens the addresses through a VISA library; here that library is the virtual
rig's (the twins of the 33522B and of the InfiniiVision scope, as a real rig's instruments
would answer), so the whole path — identity checks with each role's own query, the station
file's sensors, SYNC-triggered records, the wall clock — runs as it would in the lab.
"""

from pathlib import Path

import pytest

import shaker_daq as sd
import shaker_daq.station as station_module
from instruments import SignalGenerator
from shaker_daq.cli import main
from shaker_daq.station import IdentityError, check_identity
from simulators import open_rig

STATIONS = Path(__file__).resolve().parents[2] / "stations"
#: F/a's relative error on this 3-point run: measured 4e-5 (the scope's code steps; the
#: lab's noise is off).
REL_MC = 4e-4


@pytest.fixture
def rig(monkeypatch):
    """The empty-cup rig standing in for the system VISA library."""
    with open_rig("empty", seed=3, noise=False) as r:
        monkeypatch.setattr(station_module.pyvisa, "ResourceManager",
                            lambda *args: r.resource_manager)
        yield r


def _flags(rig, out, *more):
    return ["sweep", "--cup-mass", "0", "--generator", rig.addresses["generator"], "--scope",
            rig.addresses["scope"], "--start", "100", "--stop", "300", "--points", "3",
            "--contents", "keep", "--no-progress", "--out", str(out), *more]


def test_cli_calibrates_through_the_scope_with_the_station_file(rig, tmp_path, capsys):
    out = tmp_path / "c.h5"
    assert main(_flags(rig, out, "--station", str(STATIONS / "virtual.toml"))) == 0
    data = sd.read_run(out)
    assert data.instruments["scope"]["idn"].startswith("KEYSIGHT TECHNOLOGIES,DSO")
    snap = data.instruments["scope"]["snapshot"]
    assert snap["channels"]["force"]["sensitivity_V_per_unit"] == pytest.approx(11.24e-3)
    assert snap["recorder"]["trigger_source"] == "SYNC"
    # the empty cup: F/a is the cup's mass, from the lab's own parameters
    assert data.points["M1"] == pytest.approx(rig.lab.cup.mass, rel=REL_MC)
    assert data.station["kind"] == "visa" and data.station["station"].endswith("virtual.toml")
    assert "deprecated" not in capsys.readouterr().err


def test_old_acquisition_flag_is_a_deprecated_alias(rig, tmp_path, capsys):
    flags = _flags(rig, tmp_path / "c.h5")
    flags[flags.index("--scope")] = "--acquisition"
    assert main(flags) == 0
    assert "--acquisition is deprecated; use --scope" in capsys.readouterr().err


def test_swapped_addresses_are_named(rig, tmp_path, capsys):
    flags = _flags(rig, tmp_path / "s.h5")
    i, j = flags.index("--generator") + 1, flags.index("--scope") + 1
    flags[i], flags[j] = flags[j], flags[i]
    assert main(flags) == 1
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "IdentityError" in line and "swapped" in line and "SOUR1:FREQ?" in line


def test_a_generator_in_the_scope_role_fails_the_scope_query(rig):
    with SignalGenerator(rig.resource_manager, rig.addresses["generator"]) as gen, \
            pytest.raises(IdentityError, match=r"does not answer the scope's :TIM:RANG\?"):
        check_identity(gen, "scope")


def test_python_api_station_visa(rig):
    gen, scope = rig.addresses["generator"], rig.addresses["scope"]
    with sd.Station.visa(gen, scope) as st:
        assert st.info == {"kind": "visa", "generator": gen, "scope": scope,
                           "visa_library": "", "station": None}
        assert st.sensors is None
    with pytest.raises(ValueError, match="same address"):
        sd.Station.visa(gen, gen)
    with pytest.raises(ValueError, match="`scope` must be a VISA resource name"):
        sd.Station.visa(gen, "")
