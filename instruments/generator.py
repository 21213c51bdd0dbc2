"""Two-channel function generator, SCPI like a Keysight 33500B.

Channel 1 drives the shaker amplifier, channel 2 the flex bar's piezo benders. The SYNC
output (``sync_source``: the driven channel) is cabled to the scope's EXT TRIG: it rises at
the sine's phase 0 (in burst mode, at the burst's start). A ring-down is a burst of N cycles
(:meth:`GeneratorChannel.configure_burst`, fired by :meth:`SignalGenerator.trigger`), long
enough to reach steady state, with the scope's trigger delayed by N/f to the burst's end.
"""

from __future__ import annotations

from .base import Channel, Instrument, OneOf, Range, Setting

__all__ = ["GeneratorChannel", "SignalGenerator"]

#: Frequency range, Hz (1 µHz to 30 MHz: a 33522B's sine, square and pulse; ramp and triangle
#: stop at 200 kHz, which the instrument enforces).
FREQUENCY_RANGE = (1e-6, 30e6)
#: Standard waveforms (driver name -> SCPI short form).
FUNCTIONS = {"SIN": "SIN", "SQUARE": "SQU", "TRIANGLE": "TRI", "RAMP": "RAMP", "PULSE": "PULS",
             "NOISE": "NOIS", "PRBS": "PRBS", "ARB": "ARB", "DC": "DC"}
#: Amplitude range, volts peak-to-peak, into the amplifier input.
AMPLITUDE_RANGE = (1e-3, 10.0)
#: Largest instantaneous output, V: |offset| + amplitude/2 must not exceed it.
MAX_SWING = 5.0
#: Burst cycle count range.
BURST_CYCLES_RANGE = (1, 100_000_000)

_SWING_TOL = 1e-12


class GeneratorChannel(Channel):
    """One output of the generator (``SOURce{n}``/``OUTPut{n}``)."""

    function = Setting(
        "SOUR{ch}:FUNC?", "SOUR{ch}:FUNC {value}", kind=str, values=FUNCTIONS,
        doc="Set the waveform: 'SIN' (the rig's drive), 'SQUARE', 'TRIANGLE', 'RAMP', "
            "'PULSE', 'NOISE', 'PRBS', 'ARB' or 'DC'.")
    frequency = Setting(
        "SOUR{ch}:FREQ?", "SOUR{ch}:FREQ {value}", unit="Hz", kind=float,
        validator=Range(*FREQUENCY_RANGE),
        doc="Set the frequency in Hz, 1 µHz to 30 MHz.")
    amplitude = Setting(
        "SOUR{ch}:VOLT?", "SOUR{ch}:VOLT {value}", unit="Vpp", kind=float,
        validator=Range(*AMPLITUDE_RANGE), check="_check_swing",
        doc="Set the amplitude in volts peak-to-peak, 1 mVpp to 10 Vpp, with "
            "|offset| + amplitude/2 <= 5 V.")
    offset = Setting(
        "SOUR{ch}:VOLT:OFFS?", "SOUR{ch}:VOLT:OFFS {value}", unit="V", kind=float,
        validator=Range(-MAX_SWING, MAX_SWING), check="_check_swing",
        doc="Set the DC offset in volts, with |offset| + amplitude/2 <= 5 V.")
    output = Setting(
        "OUTP{ch}?", "OUTP{ch} {value}", kind=bool,
        doc="Switch the output on (True) or off (False).")
    burst_enabled = Setting(
        "SOUR{ch}:BURS:STAT?", "SOUR{ch}:BURS:STAT {value}", kind=bool,
        doc="Enable or disable burst mode.")
    burst_mode = Setting(
        "SOUR{ch}:BURS:MODE?", "SOUR{ch}:BURS:MODE {value}", kind=str,
        values={"TRIGGERED": "TRIG", "GATED": "GAT"},
        doc="Set the burst mode: 'TRIGGERED' (N cycles per trigger) or 'GATED'.")
    burst_cycles = Setting(
        "SOUR{ch}:BURS:NCYC?", "SOUR{ch}:BURS:NCYC {value}", kind=int,
        validator=Range(*BURST_CYCLES_RANGE),
        doc="Set the number of cycles per burst, 1 to 1e8.")
    trigger_source = Setting(
        "TRIG{ch}:SOUR?", "TRIG{ch}:SOUR {value}", kind=str,
        values={"IMMEDIATE": "IMM", "EXTERNAL": "EXT", "BUS": "BUS"},
        doc="Set the burst trigger: 'IMMEDIATE', 'EXTERNAL' or 'BUS' (``*TRG``).")

    def _check_swing(self, name: str, value: float) -> None:
        """Raise unless |offset| + amplitude/2 <= 5 V with `name` set to `value`."""
        amplitude = value if name == "amplitude" else self._known("amplitude")
        offset = value if name == "offset" else self._known("offset")
        _check_swing(amplitude, offset)

    def configure(self, *, frequency: float | None = None, amplitude: float | None = None,
                  offset: float | None = None, output: bool | None = None) -> None:
        """Set several settings, all validated (jointly for the swing) before any write.

        Writes are ordered so that the output never passes through a forbidden state.
        """
        checked = {}
        for name, value in (("frequency", frequency), ("amplitude", amplitude),
                            ("offset", offset), ("output", output)):
            if value is not None:
                checked[name] = self.settings()[name].validate(value)
        if "amplitude" in checked or "offset" in checked:
            amp = checked.get("amplitude")
            off = checked.get("offset")
            amp = self._known("amplitude") if amp is None else amp
            off = self._known("offset") if off is None else off
            _check_swing(amp, off)
            # shrink first, then grow: never exceed the swing in between
            cur_amp = self._known("amplitude")
            order = ("amplitude", "offset") if checked.get("amplitude", cur_amp) <= cur_amp \
                else ("offset", "amplitude")
        else:
            order = ()
        with self.parent._lock:
            if "frequency" in checked:
                self._write_checked("frequency", checked["frequency"])
            for name in order:
                if name in checked:
                    self._write_checked(name, checked[name])
            if "output" in checked:
                self._write_checked("output", checked["output"])

    def _write_checked(self, name, value):
        setting = self.settings()[name]
        self.write(setting.set_cmd.format(value=setting.format(value), **self._fmt))
        self._cache[name] = value

    def configure_burst(self, cycles: int, *, mode: str = "TRIGGERED",
                        trigger: str = "BUS") -> None:
        """Set up an N-cycle burst fired by `trigger`, then enable burst mode."""
        settings = self.settings()
        cycles = settings["burst_cycles"].validate(cycles)
        mode = settings["burst_mode"].validate(mode)
        trigger = settings["trigger_source"].validate(trigger)
        with self.parent._lock:
            self.burst_cycles = cycles
            self.burst_mode = mode
            self.trigger_source = trigger
            self.burst_enabled = True


def _check_swing(amplitude: float, offset: float) -> None:
    if abs(offset) + amplitude / 2 > MAX_SWING + _SWING_TOL:
        raise ValueError(
            f"`offset` = {offset:g} V with `amplitude` = {amplitude:g} Vpp exceeds the output "
            f"swing: |offset| + amplitude/2 = {abs(offset) + amplitude / 2:g} V must be "
            f"<= {MAX_SWING:g} V.")


class SignalGenerator(Instrument):
    """Two-channel sine generator (Keysight 33500B-like SCPI).

    Parameters
    ----------
    resource_manager : pyvisa.ResourceManager
        Manager that opens `address`.
    address : str
        VISA resource name.
    timeout_ms : int
        I/O timeout in milliseconds.

    Examples
    --------
    >>> gen = SignalGenerator(rig.resource_manager, rig.addresses["generator"])  # doctest: +SKIP
    >>> gen.channel(1).configure(frequency=100.0, amplitude=1.0, output=True)    # doctest: +SKIP
    """

    #: Channel numbers: 1 drives the shaker amplifier, 2 the bar's piezo benders.
    SHAKER, BAR = 1, 2

    sync = Setting("OUTP:SYNC?", "OUTP:SYNC {value}", kind=bool,
                   doc="Switch the SYNC output (to the scope's EXT TRIG) on or off.")
    sync_source = Setting("OUTP:SYNC:SOUR?", "OUTP:SYNC:SOUR {value}", kind=str,
                          values={"CH1": "CH1", "CH2": "CH2"},
                          doc="Set the channel whose phase 0 (or burst start) SYNC marks.")

    def __init__(self, resource_manager, address: str, *, timeout_ms: int = 2000,
                 name: str | None = None):
        super().__init__(resource_manager, address, timeout_ms=timeout_ms,
                         name=name or "generator")
        self.channels = [GeneratorChannel(self, n) for n in (1, 2)]

    def channel(self, number: int) -> GeneratorChannel:
        """Channel `number` (1 = shaker amplifier, 2 = piezo benders)."""
        OneOf((1, 2))("number", number)
        return self.channels[number - 1]

    def trigger(self) -> None:
        """Send a bus trigger (``*TRG``) to fire a burst."""
        self.write("*TRG")

    def _all_channels(self):
        return self.channels
