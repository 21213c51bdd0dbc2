"""Virtual rig throughput: waveform fetches per second and frequency-step point rate.

Run: ``python benchmarks/bench_rig.py`` (about half a minute).

Table 1 — 4-channel float32 records of the invented DAQ fetched per second through pyvisa and
the twins' glue. "fetch" repeats ``FETC:WAV?`` on one record; "acquire" is a full record (INIT,
*OPC?, fetch, STAT:OVLD?) including the lab's physics; "error" is the largest difference
between a fetch and the record's first fetch (the glue must deliver the same bytes). The
oscilloscope's rates, beside plain pyvisa-sim, are in ``benchmarks/bench_scope.py``.

Table 2 — a bare frequency-step loop on the empty cup (set FREQ, acquire force and both
accelerometers, demodulate, F/mean(a)): points per second and the error of F/a against M_c
computed from the cup's geometry.
"""

import time

import numpy as np

from instruments import Acquisition, SignalGenerator
from simulators import open_rig

CHANNELS = ["force", "accel_a", "accel_b", "accel_bar"]


def _demod(t, x, f):
    try:
        from analysis.phasors import demodulate

        return complex(demodulate(t, x, f))
    except ImportError:  # pragma: no cover - before analysis.phasors lands
        w = 2 * np.pi * f
        a = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
        c, *_ = np.linalg.lstsq(a, x, rcond=None)
        return c[0] + 1j * c[1]


def _bench(n_samples, what, budget_s, max_reps):
    with open_rig("empty", seed=0) as rig:
        gen = SignalGenerator(rig.resource_manager, rig.addresses["generator"])
        daq = Acquisition(rig.resource_manager, rig.addresses["acquisition"], timeout_ms=60000)
        gen.channel(1).configure(frequency=1000.0, amplitude=1.0, output=True)
        daq.record_length = n_samples
        daq.acquire(CHANNELS)
        first = daq.fetch_volts(CHANNELS)
        err = 0.0
        reps, t0, c0 = 0, time.perf_counter(), time.process_time()
        while reps < max_reps and (time.perf_counter() - t0 < budget_s or reps < 2):
            if what == "fetch":
                again = daq.fetch_volts(CHANNELS)
                err = max(err, max(float(np.max(np.abs(again[c] - first[c])))
                                   for c in CHANNELS))
            else:
                daq.acquire(CHANNELS)
            reps += 1
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        gen.close()
        daq.close()
    return reps / dt, reps / cpu, err


def table_fetch():
    print("Table 1: 4-channel float32 records of the invented DAQ through the glue")
    print("(records/s of wall time, and per CPU second: the machine may be shared)")
    print(f"{'samples':>8} {'what':>8} {'records/s':>10} {'per CPU-s':>10} {'MB/s':>8} "
          f"{'error':>8}")
    for n in (1024, 8192, 65536):
        for what in ("fetch", "acquire"):
            rate, cpu_rate, err = _bench(n, what, budget_s=2.0, max_reps=20000)
            mb = rate * 4 * n * len(CHANNELS) / 1e6
            print(f"{n:8d} {what:>8} {rate:10.1f} {cpu_rate:10.1f} {mb:8.1f} "
                  f"{err if what == 'fetch' else float('nan'):8.1e}")


def table_step_loop():
    print("\nTable 2: frequency-step loop on the empty cup (set FREQ, acquire, demodulate)")
    print(f"{'samples':>8} {'points':>7} {'points/s':>9} {'per CPU-s':>10} "
          f"{'max |F/a-Mc|/Mc':>17}")
    for n in (2048, 8192):
        with open_rig("empty", seed=0) as rig:
            cup = rig.lab.cup
            m_c = cup.density * np.pi * (cup.outer_radius**2 * cup.height
                                         - cup.cavity_radius**2 * cup.cavity_depth) \
                + cup.hardware_mass
            gen = SignalGenerator(rig.resource_manager, rig.addresses["generator"])
            daq = Acquisition(rig.resource_manager, rig.addresses["acquisition"])
            daq.record_length = n
            ch = gen.channel(1)
            ch.configure(amplitude=1.0, output=True)
            freqs = np.linspace(50.0, 1000.0, 200)
            errs = []
            t0, c0 = time.perf_counter(), time.process_time()
            for f in freqs:
                ch.frequency = f
                rec = daq.acquire(["force", "accel_a", "accel_b"])
                F = _demod(rec.t, rec.data["force"], f)
                a = 0.5 * (_demod(rec.t, rec.data["accel_a"], f)
                           + _demod(rec.t, rec.data["accel_b"], f))
                errs.append(abs(F / a - m_c) / m_c)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            gen.close()
            daq.close()
        print(f"{n:8d} {len(freqs):7d} {len(freqs) / dt:9.1f} {len(freqs) / cpu:10.1f} "
              f"{max(errs):17.2e}")


if __name__ == "__main__":
    table_fetch()
    table_step_loop()
