"""Records per second through the oscilloscope twin, beside plain pyvisa-sim.

Run: ``python benchmarks/bench_scope.py`` (about twenty seconds).

"fetch": the driver's fetch of one acquired record, four channels of N points as 16-bit WORD
blocks (``*OPC?``, then per channel ``:WAV:SOUR CHANn;PRE?`` and ``:WAV:DATA?``), served by the
twin (:mod:`simulators.infiniivision`) and, for the same messages and block sizes, by plain
pyvisa-sim from a static YAML (its reader moves one byte per loop). "acquire": a whole record
through the twin (``:SINGle`` on the generator's SYNC, the lab's physics, the fetch). "noise":
the force record's white noise (rms of its second difference / √6) in 12-bit steps of its
±0.4 V range: the sensor's and the front end's noise after HRES, the twin's error budget.
"""

import time

import numpy as np
import pyvisa
import yaml

from instruments import InfiniiVisionScope, SignalGenerator
from simulators import open_rig

ADDRESS = "TCPIP0::plain-scope.local::inst0::INSTR"


def _rate(action, budget_s=2.0, max_reps=5000):
    reps, t0, c0 = 0, time.perf_counter(), time.process_time()
    while reps < max_reps and (time.perf_counter() - t0 < budget_s or reps < 3):
        action()
        reps += 1
    return reps / (time.perf_counter() - t0), reps / max(time.process_time() - c0, 1e-9)


def twin(n, what):
    with open_rig("empty", seed=0) as rig:
        gen = SignalGenerator(rig.resource_manager, rig.addresses["generator"])
        scope = InfiniiVisionScope(rig.resource_manager, rig.addresses["scope"])
        gen.channel(1).configure(frequency=1000.0, amplitude=1.0, output=True)
        scope.sample_rate, scope.record_length, scope.trigger_source = 51200.0, n, "SYNC"
        for ch in scope.channels.values():
            ch.range = 0.4
        rec = scope.acquire()
        # white noise of the force record in 12-bit steps of its range: the second
        # difference of a smooth 1 kHz tone at 51.2 kSa/s is noise (its rms / √6)
        step = 0.8 / 2 ** 12 / scope.channels["force"].sensitivity
        spread = np.std(np.diff(rec.data["force"], 2)) / np.sqrt(6) / step
        rate = _rate(scope.fetch if what == "fetch" else scope.acquire)
        gen.close()
        scope.close()
    return rate, spread


def plain(n, path):
    block = f"#{len(str(2 * n))}{2 * n}" + "A" * (2 * n)
    device = {"eom": {"TCPIP INSTR": {"q": "\n", "r": "\n"}}, "delimiter": "",
              "error": {"error_queue": [{"q": "SYST:ERR?", "default": '+0,"No error"',
                                         "command_error": '-113,"Undefined header"'}]},
              "dialogues": [{"q": "*OPC?", "r": "1"},
                            *({"q": f":WAV:SOUR CHAN{k};PRE?",
                               "r": f"+1,+3,+{n},+1,+1.9531250E-05,+0.0E+00,+0,"
                                    "+1.2207031E-05,+0.0E+00,+32768"} for k in (1, 2, 3, 4)),
                            {"q": ":WAV:DATA?", "r": block}]}
    path.write_text(yaml.safe_dump({"spec": "1.1", "devices": {"scope": device},
                                    "resources": {ADDRESS: {"device": "scope"}}}))
    rm = pyvisa.ResourceManager(f"{path}@sim")
    scope = InfiniiVisionScope(rm, ADDRESS)
    scope.record_length = n
    rate = _rate(scope.fetch, budget_s=3.0, max_reps=50)
    scope.close()
    rm.close()
    return rate


def main():
    import tempfile
    from pathlib import Path

    print("Records/s, 4 channels, WORD, through pyvisa (wall, and per CPU second)")
    print(f"{'points':>7} {'served by':>13} {'what':>8} {'records/s':>10} {'per CPU-s':>10} "
          f"{'MB/s':>7} {'noise/step':>13}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (1024, 8192, 65536):
            for what in ("fetch", "acquire"):
                (rate, cpu), spread = twin(n, what)
                print(f"{n:7d} {'twin':>13} {what:>8} {rate:10.1f} {cpu:10.1f} "
                      f"{rate * 8 * n / 1e6:7.1f} {spread:13.2f}")
            if n <= 8192:
                rate, cpu = plain(n, Path(tmp) / f"plain{n}.yaml")
                print(f"{n:7d} {'plain pyvisa-sim':>13} {'fetch':>8} {rate:10.1f} {cpu:10.1f} "
                      f"{rate * 8 * n / 1e6:7.1f} {'-':>13}")


if __name__ == "__main__":
    main()
