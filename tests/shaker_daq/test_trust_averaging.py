"""Coherent averaging: averages 1 … 16 give M_c, |F|, |a| and the bar's f_R, Q of the noise-free
rig within the noise the rig's sensors and digitiser predict (falling as 1/√N); the interlock
trips at the first record above its limit whatever the averaging."""

import dataclasses
import math

import numpy as np
import pytest

import shaker_daq as sd
import simulators.infiniivision as scope_twin
from analysis.bar_scan import analyse_bar
from instruments import InfiniiVisionScope
from shaker_daq.plans import LinearPlan, ListPlan
from simulators.sensors import DEFAULT_SENSORS

AVERAGES = (1, 2, 3, 4, 8, 16)
#: The cup's sensors 1000× noisier than the defaults: their noise (≥ 4 code steps at the
#: fitted ranges) dithers the scope's 12-bit converter, so a record's error is random and
#: its average falls as 1/√N. With the default sensors the code steps, not the noise, set the
#: floor (σ ≈ 0.07 step for the force): a fixed error in every phase-locked record, which no
#: averaging removes.
DITHERED = {n: dataclasses.replace(s, noise_rms=1000 * s.noise_rms)
            for n, s in DEFAULT_SENSORS.items()}
SEEDS = (0, 1, 2)
CUP_PLAN = LinearPlan(400.0, 2000.0, 8)
BAR_PLAN = LinearPlan(3009.0, 3019.0, 11)  # the empty bar: 3014 Hz, Q 1004 (3 Hz wide)


def sigma(name, input_range, n_samples, sample_rate, sensors=DEFAULT_SENSORS):
    """Per-sample noise of a channel in engineering units: the sensor's own noise
    (simulators.sensors), the scope's front end (0.1 % of the screen, reduced by the
    high-resolution boxcar) and the quantisation step's LSB/√12 (simulators.infiniivision)."""
    s = sensors[name]
    full = 2.0 * input_range                                 # the screen, 8 divisions
    span = n_samples / sample_rate
    rate = min(scope_twin.MAX_RATE, scope_twin.MEMORY / span) / 2  # > 2 channels on
    decimation = max(round(rate * span) / n_samples, 1.0)
    bits = int(min(8 + 0.5 * math.log2(decimation), 12))
    front = scope_twin.FRONT_END_NOISE * full / math.sqrt(decimation)
    lsb = full / 2**bits
    return math.hypot(s.noise_rms * s.sensitivity, front, lsb / math.sqrt(12)) / s.sensitivity


def component_var(name, input_range, n_samples, averages, sample_rate,
                  sensors=DEFAULT_SENSORS):
    """Variance of one real component of a demodulated phasor: 2σ²/N per record, /averages."""
    return 2 * sigma(name, input_range, n_samples, sample_rate, sensors) ** 2 \
        / (n_samples * averages)


def record_samples(proc, f_hz):
    st = proc.settings
    return max(st.record_length, math.ceil(st.min_periods * proc.sample_rate_hz / f_hz))


def run(cls, scene, plan, averages, seed, noise=True, sensors=None, **kw):
    settings = sd.Settings(averages=averages, record_length=512)
    extra = {} if sensors is None else {"sensors": sensors}
    with sd.Station.virtual(scene, seed=seed, noise=noise, **extra) as st:
        proc = cls(st, plan, settings=settings, **kw)
        res = proc.run()
    assert res.ok, res.message
    return proc, res


def cup_noise(proc, res, averages):
    """Predicted standard deviations of |F|, |a| per point and of M_c."""
    p = res.points
    chans = proc.acquired_channels
    var_m = []
    sd_f, sd_a = [], []
    for i, f in enumerate(p["frequency"]):
        n = record_samples(proc, f)
        r = dict(zip(chans, p["input_range"][i], strict=True))
        fs = proc.sample_rate_hz
        vf = component_var("force", r["force"], n, averages, fs, DITHERED)
        va = (component_var("accel_a", r["accel_a"], n, averages, fs, DITHERED)
              + component_var("accel_b", r["accel_b"], n, averages, fs, DITHERED)) / 4
        force, accel = abs(p["force"][i]), abs(p["accel"][i])
        sd_f.append(math.sqrt(vf))
        sd_a.append(math.sqrt(va))
        var_m.append(abs(p["mass_total"][i]) ** 2 * (vf / force**2 + va / accel**2))
    return np.array(sd_f), np.array(sd_a), math.sqrt(sum(var_m)) / len(var_m)


def test_cup_averages_agree_within_the_noise():
    _, clean = run(sd.EmptyCupCalibration, "granular", CUP_PLAN, 1, 0, noise=False,
                   sensors=DITHERED)
    z_mc, z_f, z_a = [], [], []
    for seed in SEEDS:
        for m in AVERAGES:
            proc, res = run(sd.EmptyCupCalibration, "granular", CUP_PLAN, m, seed,
                            sensors=DITHERED)
            sd_f, sd_a, sd_mc = cup_noise(proc, res, m)
            z_mc.append((res.results["cup_mass"] - clean.results["cup_mass"]) / sd_mc)
            z_f += list((res.points["force_abs"] - clean.points["force_abs"]) / sd_f)
            z_a += list((res.points["accel_abs"] - clean.points["accel_abs"]) / sd_a)
    for name, z in (("M_c", z_mc), ("|F|", z_f), ("|a|", z_a)):
        z = np.asarray(z)
        assert np.max(np.abs(z)) < 5, (name, z)
        # the predicted noise is the actual one (neither loose nor tight by more than 2x)
        assert 0.5 < np.sqrt(np.mean(z**2)) < 2.0, (name, np.sqrt(np.mean(z**2)))


def test_bar_averages_agree_within_the_noise():
    proc0, clean = run(sd.BarScan, "empty", BAR_PLAN, 1, 0, noise=False, contents="empty")
    (mode0,) = clean.results["resonances"]
    # noise of f_R and Q by Monte Carlo: the noise-free a plus the rig's noise per point
    p = clean.points
    chans = proc0.acquired_channels
    rng = np.random.default_rng(12345)
    fits = []
    for _ in range(60):
        noisy = []
        for i, f in enumerate(p["frequency"]):
            n = record_samples(proc0, f)
            r = dict(zip(chans, p["input_range"][i], strict=True))
            sa = math.sqrt(component_var("accel_bar", r["accel_bar"], n, 1,
                                         proc0.sample_rate_hz))
            da = sa * complex(*rng.standard_normal(2))  # the SYNC phase is exact: no drive noise
            noisy.append(p["accel_ref"][i] + da)
        (m,) = analyse_bar(p["frequency"], np.array(noisy))["resonances"]
        fits.append((m["f_hz"], m["q"]))
    sd_f1, sd_q1 = np.std(fits, axis=0)
    z_f, z_q = [], []
    for seed in SEEDS:
        for m in AVERAGES:
            _, res = run(sd.BarScan, "empty", BAR_PLAN, m, seed, contents="empty")
            (mode,) = res.results["resonances"]
            z_f.append((mode["f_hz"] - mode0["f_hz"]) / (sd_f1 / math.sqrt(m)))
            z_q.append((mode["q"] - mode0["q"]) / (sd_q1 / math.sqrt(m)))
    for name, z in (("f_R", z_f), ("Q", z_q)):
        z = np.asarray(z)
        assert np.max(np.abs(z)) < 5, (name, z)
        assert 0.4 < np.sqrt(np.mean(z**2)) < 2.5, (name, np.sqrt(np.mean(z**2)))
    # the paper's empty bar (the bug gave 3013.28 Hz, Q 1352 at 4 averages)
    assert mode0["f_hz"] == pytest.approx(3014.0, abs=1e-3)
    assert mode0["q"] == pytest.approx(1004.0, rel=1e-3)


@pytest.mark.parametrize("averages", [1, 4, 16])
def test_interlock_trips_at_the_first_record_above_the_limit(averages, monkeypatch):
    plan = ListPlan([2000.0, 1500.0, 1000.0, 500.0, 100.0])  # |a| rises as f falls
    with sd.Station.virtual("granular", seed=3) as st:
        free = sd.CupSweep(st, plan, cup_mass=0.15).run()
    peaks = np.maximum(np.abs(free.points["accel_a"]), np.abs(free.points["accel_b"]))
    assert np.all(np.diff(peaks) > 0.3)
    limit = 0.5 * (peaks[2] + peaks[3])  # between the third and fourth point
    records = []
    original = InfiniiVisionScope.acquire

    def counting(self, channels=None):
        records.append(lab.generator[1].frequency_hz)  # the record's drive frequency
        return original(self, channels)

    monkeypatch.setattr(InfiniiVisionScope, "acquire", counting)
    with sd.Station.virtual("granular", seed=3) as st:
        lab = st.rig.lab
        res = sd.CupSweep(st, plan, cup_mass=0.15,
                          settings=sd.Settings(averages=averages, max_accel=limit)).run()
        assert not st.rig.lab.generator[1].output
    assert res.status == "aborted" and res.n_points == 3
    assert f"at 500 Hz (record 1 of {averages})" in res.message
    # every earlier point took its records (autorange may take more), 500 Hz only one
    for f in (2000.0, 1500.0, 1000.0):
        assert records.count(f) >= averages and records.count(f) % averages == 0
    assert records.count(500.0) == 1 and records[-1] == 500.0
