"""The glove-box campaign on the real-instrument path: generator, scope and the hygrometer's two
DMMs at the station file's addresses, the transmitter's scaling from the station file, the
operator prompted for every salt swap, and a resume that reopens all four instruments.

The VISA library standing in for the lab's is the virtual rig's (its 33522B, InfiniiVision and
34465A twins in the glove box); the wall clock is replaced by the rig's virtual one, so the
campaign's hours pass in seconds.
"""

from pathlib import Path

import pytest

import shaker_daq.station as station_module
from instruments import TransmitterScaling, load_station
from shaker_daq.campaign import GloveBoxCampaign, paper_plan, read_campaign, resume_campaign
from shaker_daq.cli import main
from shaker_daq.station import Station
from simulators import open_rig

STATIONS = Path(__file__).resolve().parents[2] / "stations"
#: Three epochs: dry, after the swap to K₂CO₃ at 6 h, after the swap to NaCl at 40 h.
EPOCHS = [3.0, 30.0, 50.0]
PLANS = {"cup": {"kind": "lin", "start_hz": 500.0, "stop_hz": 7500.0, "points": 24},
         "bar": {"kind": "adaptive", "start_hz": 2000.0, "stop_hz": 4500.0,
                 "coarse_points": 31}}
#: The hygrometer (34465A twins at 10 PLC on the 0–1 V outputs) against the box's own
#: humidity at the epoch's hour: measured within 4.4e-8 RH (the stored value has 7 digits).
HUMIDITY_TOL = 5e-7


@pytest.fixture
def rig(monkeypatch):
    """The virtual rig in the paper's glove box, standing in for the lab's VISA library and
    clock."""
    plan = paper_plan(EPOCHS, **PLANS)
    with open_rig("granular", seed=0, glovebox=plan.glovebox()) as r:
        monkeypatch.setattr(station_module.pyvisa, "ResourceManager",
                            lambda *args: r.resource_manager)
        monkeypatch.setattr(station_module, "WallClock", lambda: r.clock)
        yield r, plan


def _station_file(tmp_path, humidity_percent="[0.0, 100.0]"):
    text = (STATIONS / "virtual.toml").read_text(encoding="utf-8")
    text = text.replace("humidity_percent = [0.0, 100.0]",
                        f"humidity_percent = {humidity_percent}")
    path = tmp_path / "station.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_station_file_carries_the_hygrometer(rig, tmp_path):
    r, _ = rig
    loaded = load_station(STATIONS / "virtual.toml")
    assert loaded.dmm_humidity == r.addresses["dmm_humidity"]
    assert loaded.dmm_temperature == r.addresses["dmm_temperature"]
    assert loaded.transmitter == TransmitterScaling((0.0, 100.0), (-40.0, 80.0), 1.0)
    with Station.visa(station=STATIONS / "virtual.toml") as st:
        assert st.addresses["dmm_humidity"] == r.addresses["dmm_humidity"]
        assert st.info["dmm_temperature"] == r.addresses["dmm_temperature"]
        again = Station.from_info(st.info, operator=print)
        assert again.addresses == st.addresses and again.transmitter == st.transmitter
        assert again.operator is print


def test_real_rig_campaign_prompts_swaps_reads_dmms_and_resumes(rig, tmp_path):
    r, plan = rig
    prompts = []
    out = tmp_path / "real.h5"
    with Station.visa(station=_station_file(tmp_path), operator=prompts.append) as st:
        camp = GloveBoxCampaign(st, plan, out=out)
        camp.on_epoch = lambda k, rec: camp.control.abort("cut after the first epoch")
        assert camp.run().status == "aborted"
    first = read_campaign(out)
    assert len(first["epochs"]) == 1 and first["station"]["dmm_humidity"]
    assert prompts == ["empty", "fill"]           # calibration: empty cup and bar, then fill
    # the resume reopens generator, scope and both DMMs from the file, with the operator
    resumed = []
    assert resume_campaign(out, operator=resumed.append).ok
    assert resumed == ["swap:K2CO3", "swap:NaCl"]
    data = read_campaign(out)
    box = r.lab.environment.box
    for s in data["summary"]:
        assert s["humidity"] == pytest.approx(float(box.humidity(s["hour"] * 3600.0)),
                                              abs=HUMIDITY_TOL)


def test_the_transmitter_scaling_is_the_station_files(rig, tmp_path):
    """A transmitter declared as 0–50 %RH over 0–1 V reads the (0–100 %RH) twin's output
    as half the humidity: the scaling comes from the file, not from code."""
    r, plan = rig
    short = paper_plan(EPOCHS[:1], **PLANS)
    out = tmp_path / "half.h5"
    with Station.visa(station=_station_file(tmp_path, "[0.0, 50.0]"),
                      operator=lambda action: None) as st:
        assert GloveBoxCampaign(st, short, out=out).run().ok
    s = read_campaign(out)["summary"][0]
    truth = float(r.lab.environment.box.humidity(s["hour"] * 3600.0))
    assert s["humidity"] == pytest.approx(truth / 2, abs=HUMIDITY_TOL)


@pytest.mark.parametrize("extra, message", [
    ('[dmm_humidity]\naddress = "A"\n', r"\[dmm_temperature\] is missing"),
    ('[transmitter]\nhumidity = [0, 100]\n', "unknown keys"),
    ('[transmitter]\ntemperature_c = [0]\n', "must be two numbers"),
    ('[transmitter]\nfull_scale_v = -1\n', "full_scale_v"),
])
def test_bad_hygrometer_sections_are_named(tmp_path, extra, message):
    base = "\n".join(line for line in (STATIONS / "virtual.toml").read_text(
        encoding="utf-8").split("\n[dmm_humidity]")[0].splitlines())
    path = tmp_path / "bad.toml"
    path.write_text(base + "\n" + extra, encoding="utf-8")
    with pytest.raises(ValueError, match=message):
        load_station(path)


def test_dmm_addresses_must_be_their_own(rig):
    r, _ = rig
    gen, scope = r.addresses["generator"], r.addresses["scope"]
    with pytest.raises(ValueError, match="need their own addresses"):
        Station.visa(gen, scope, dmm_humidity=scope, dmm_temperature="X")
    with pytest.raises(ValueError, match="needs both DMMs"):
        Station.visa(gen, scope, dmm_humidity="X")


def test_cli_refuses_dmms_without_real_instruments(tmp_path, capsys):
    assert main(["campaign", "--dmm-humidity", "X", "--out", str(tmp_path / "c.h5")]) == 2
    assert "for real instruments" in capsys.readouterr().err
