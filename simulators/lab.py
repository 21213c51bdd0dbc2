"""The lab model behind the simulated instruments: one generator, the shaker + cup, the flex bar.

The pyvisa-sim handlers read and write :attr:`Lab.generator` and call :meth:`Lab.acquire` under
:attr:`Lab.lock`. Everything is linear and steady state at the generator's current settings:
each record is Re[X e^(−iωt)] per channel, X from cached transfer functions at the drive
frequency (see :mod:`simulators.shaker`, :mod:`simulators.bar`), plus seeded noise, then clipped
and quantised by the digitiser (:mod:`simulators.sensors`). The digitiser's anti-alias
filter is ideal: tones at or above half the sample rate are not seen (and a ring-down's
transient is band-limited at the Nyquist frequency).

Sample k of a record is at virtual time t₀ + k/fs, t₀ = ``lab.clock.time()`` when the record
starts; the generator's phase is referred to t = 0 (v₁(t) = offset + (Vpp/2) sin ωt), so the
phase of every channel relative to the drive is that of the physics.

Noise is drawn per channel from a generator seeded by (seed, channel, generator settings,
acquisition settings, records since the generator settings last changed): a run resumed on a
fresh lab with the same seed reproduces the noise of the uninterrupted run, record for record.

Channels: "force" (gauge, V), "accel_a", "accel_b" (the cup's two accelerometers), "accel_bar"
(under the bar's cavity), "drive" (monitor of generator channel 1, the shaker amplifier's input)
and, as an extra, "drive_bar" (monitor of channel 2, the piezo benders).
"""

import threading
import zlib

import numpy as np

from simulators.bar import VirtualBar
from simulators.clock import VirtualClock
from simulators.media import EmptyMedium
from simulators.sensors import DEFAULT_SENSORS, digitise
from simulators.shaker import Cup, CupRig, Shaker
from simulators.waveforms import harmonics

__all__ = ["Lab", "Generator", "GeneratorChannel", "CHANNELS", "DEFAULT_RANGE"]

#: Channels of the acquisition, in their canonical order.
CHANNELS = ("force", "accel_a", "accel_b", "accel_bar", "drive", "drive_bar")
#: Longest free decay computed after a burst (a later record reads the bar at rest).
_MAX_RINGDOWN_SAMPLES = 1 << 22
#: Input range (V) of a channel not named in `ranges`.
DEFAULT_RANGE = 10.0
#: Waveforms of the generator. "DC" outputs only the offset; the periodic ones drive the lab
#: as the sum of their harmonics in band (:mod:`simulators.waveforms`); noise, PRBS and
#: arbitrary waveforms are not modelled (only their offset reaches the lab).
FUNCTIONS = ("SIN", "SQU", "TRI", "RAMP", "PULS", "PRBS", "NOIS", "ARB", "DC")


class GeneratorChannel:
    """One output of the signal generator (state only; the drivers talk SCPI to the sim).

    Attributes
    ----------
    function : str
        "SIN" or "DC".
    frequency_hz : float
        > 0.
    amplitude_vpp : float
        Peak-to-peak amplitude (V), >= 0.
    offset_v : float
        DC offset (V).
    output : bool
        Output relay on/off; off means 0 V.
    """

    _FIELDS = ("function", "frequency_hz", "amplitude_vpp", "offset_v", "output", "phase_deg",
               "inverted", "shape", "burst")
    DEFAULTS = {"function": "SIN", "frequency_hz": 1000.0, "amplitude_vpp": 0.1,
                "offset_v": 0.0, "output": False, "phase_deg": 0.0, "inverted": False,
                "shape": None, "burst": None}

    def __init__(self, number, on_change=None):
        object.__setattr__(self, "number", number)
        object.__setattr__(self, "_on_change", on_change)
        self.reset()

    def reset(self):
        """Power-on defaults (as a 33500B after *RST): SIN, 1 kHz, 100 mVpp, 0 V, off."""
        for name, value in self.DEFAULTS.items():
            setattr(self, name, value)

    def __setattr__(self, name, value):
        if name not in self._FIELDS:
            raise AttributeError(f"GeneratorChannel has no setting {name!r}.")
        if name == "function":
            value = str(value).upper()
            if value not in FUNCTIONS:
                raise ValueError(f"`function` must be one of {FUNCTIONS}, got {value!r}.")
        elif name in ("output", "inverted"):
            if not isinstance(value, bool | np.bool_ | int) or value not in (0, 1):
                raise ValueError(f"`{name}` must be a bool, got {value!r}.")
            value = bool(value)
        elif name == "shape":
            value = None if value is None else dict(value)
        elif name == "burst":
            if value is not None:
                cycles, start = value
                if not (cycles == np.inf or (isinstance(cycles, int | np.integer)
                                             and cycles >= 1)):
                    raise ValueError(f"`burst` cycles must be an int >= 1, got {cycles!r}.")
                value = (cycles, None if start is None else float(start))
        else:
            value = float(value)
            if not np.isfinite(value):
                raise ValueError(f"`{name}` must be finite, got {value!r}.")
            if name == "frequency_hz" and value <= 0:
                raise ValueError(f"`frequency_hz` must be > 0, got {value!r}.")
            if name == "amplitude_vpp" and value < 0:
                raise ValueError(f"`amplitude_vpp` must be >= 0, got {value!r}.")
        old = self.__dict__.get(name)
        object.__setattr__(self, name, value)
        if old != value and self._on_change is not None:
            self._on_change(self.number, name, old, value)

    def update(self, fields):
        """Set several fields at once (each validated and reported as by assignment)."""
        for name, value in fields.items():
            if getattr(self, name) != value:
                setattr(self, name, value)

    def state(self):
        """The settings as a tuple (function, frequency_hz, amplitude_vpp, offset_v, output).

        The extras (phase, polarity, shape, burst) follow only when not at their defaults, so
        a sine's noise seeds stay those of a plain sine.
        """
        base = tuple(getattr(self, f) for f in self._FIELDS[:5])
        extra = tuple(repr(getattr(self, f)) for f in self._FIELDS[5:]
                      if getattr(self, f) != self.DEFAULTS[f])
        return base + extra

    def as_dict(self):
        """The settings as a dict."""
        return {f: getattr(self, f) for f in self._FIELDS}

    def __repr__(self):
        return f"GeneratorChannel({self.number}, {self.as_dict()})"


class Generator:
    """The two-channel generator's state: ``gen[1]`` drives the shaker, ``gen[2]`` the bar."""

    def __init__(self, on_change=None):
        self.channels = (GeneratorChannel(1, on_change), GeneratorChannel(2, on_change))

    def __getitem__(self, number):
        return self.channel(number)

    def channel(self, number):
        """Channel 1 or 2."""
        if number not in (1, 2):
            raise ValueError(f"`number` must be 1 or 2, got {number!r}.")
        return self.channels[number - 1]

    def reset(self):
        """Both channels to their power-on defaults."""
        for ch in self.channels:
            ch.reset()

    def state(self):
        """Both channels' settings as a tuple."""
        return tuple(ch.state() for ch in self.channels)


def _carrier(phase0, step, n, block=128):
    """e^(−i(phase0 + step·k)), k = 0 … n−1, as an outer product of two short exponentials."""
    rows = -(-n // block)
    inner = np.exp(-1j * step * np.arange(block))
    outer = np.exp(-1j * (phase0 + step * block * np.arange(rows)))
    return (outer[:, None] * inner[None, :]).ravel()[:n]


def _float_bits(values):
    return [int(v) for v in np.asarray(values, np.float64).view(np.uint64)]


class Lab:
    """The physical model of the rig, shared by every simulated instrument.

    Parameters
    ----------
    seed : int
        Seed of all noise.
    medium : Medium, optional
        Contents of the cup and the bar's cavity (default :class:`EmptyMedium`).
    cup : Cup, optional
    shaker : Shaker, optional
    bar : VirtualBar, optional
        Default: the paper's bar, f₀ = 3014 Hz, Q₀ = 1004.
    noise : bool
        Add sensor and digitiser noise (quantisation and clipping always apply).
    sensors : dict, optional
        Name → :class:`~simulators.sensors.Sensor`, the true sensitivities (default
        :data:`~simulators.sensors.DEFAULT_SENSORS`).
    clock : VirtualClock, optional

    Attributes
    ----------
    clock : VirtualClock
    lock : threading.RLock
        Held by :meth:`acquire`; the handlers hold it around any sequence of state changes.
    generator : Generator
        ``lab.generator[1]`` and ``lab.generator[2]``.
    cup, shaker, bar, medium, sensors
    """

    def __init__(self, seed=0, medium=None, cup=None, shaker=None, bar=None, noise=True,
                 sensors=None, clock=None):
        if not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"`seed` must be a non-negative int, got {seed!r}.")
        self.seed = int(seed)
        self.noise = bool(noise)
        self.clock = VirtualClock() if clock is None else clock
        self.lock = threading.RLock()
        self.cup = Cup() if cup is None else cup
        self.shaker = Shaker() if shaker is None else shaker
        self._rig = CupRig(self.shaker, self.cup)
        self.bar = VirtualBar() if bar is None else bar
        self.sensors = dict(DEFAULT_SENSORS if sensors is None else sensors)
        missing = set(CHANNELS) - set(self.sensors)
        if missing:
            raise ValueError(f"`sensors` lacks channels {sorted(missing)}.")
        self._generator_version = 0
        self._records_since_change = 0
        self._last_version = -1
        self._bar_switched_off = False
        self.generator = Generator(self._generator_changed)
        self.medium = None
        self.set_medium(EmptyMedium() if medium is None else medium)
        #: Optional ``.update(lab)`` called before each record or scope window (the glove box).
        self.environment = None

    # -- state ----------------------------------------------------------------------------------
    def _generator_changed(self, number, name, old, new):
        self._generator_version += 1
        if number == 2 and name == "output":
            self._bar_switched_off = bool(old) and not new

    def set_medium(self, medium, bar_medium=None):
        """Fill the cup and the bar's cavity alike with `medium` (the operator's pour), or the
        bar's with `bar_medium` (the glove box: the two cavities equilibrate apart)."""
        for m in (medium, bar_medium):
            for attr in ("effective_mass", "static_mass", "name"):
                if m is not None and not hasattr(m, attr):
                    raise ValueError(f"`medium` must have `.{attr}`, got {m!r}.")
        with self.lock:
            self.medium = medium
            self.bar.set_medium(medium if bar_medium is None else bar_medium)
            self._cup_cache = {}

    def describe(self):
        """The model's parameters as a plain dict (for a run file's instrument snapshot)."""
        from dataclasses import asdict

        cb = self.bar.cavity_bar
        return {
            "seed": self.seed, "noise": self.noise,
            "medium": {"name": self.medium.name, "static_mass_kg": float(self.medium.static_mass),
                       "type": type(self.medium).__name__},
            "cup": {**asdict(self.cup), "mass_kg": float(self.cup.mass)},
            "shaker": asdict(self.shaker),
            "bar": {"loss_factor": float(cb.bar.loss_factor), "hinge": float(cb.hinge),
                    "piezo_coefficient": self.bar.piezo_coefficient,
                    "drive_position": self.bar.drive_position},
            "sensors": {k: asdict(v) for k, v in self.sensors.items()},
        }

    def cup_response(self, omega):
        """(force, accel_a, accel_b) per volt on generator ch 1 at `omega` (cached)."""
        key = float(omega)
        hit = self._cup_cache.get(key)
        if hit is None:
            m = complex(self.medium.effective_mass(key))
            hit = tuple(complex(v) for v in self._rig.response(key, m))
            if len(self._cup_cache) > 4096:
                self._cup_cache.clear()
            self._cup_cache[key] = hit
        return hit

    # -- acquisition ----------------------------------------------------------------------------
    def _noise_key(self, settings, count):
        """Entropy words of a record's noise: seed, count, generator and acquisition settings."""
        words = [self.seed, count]
        for st in self.generator.state():
            words += [zlib.crc32(st[0].encode()), int(st[4])] + _float_bits(st[1:4])
            if len(st) > 5:  # phase, polarity, shape, burst away from their defaults
                words.append(zlib.crc32("|".join(st[5:]).encode()))
        return words + settings

    @staticmethod
    def _noise_rng(key, channel):
        """Independent stream per channel (spawn key = its index in CHANNELS)."""
        seq = np.random.SeedSequence(key, spawn_key=(CHANNELS.index(channel),))
        return np.random.Generator(np.random.PCG64(seq))

    def acquire(self, channels=None, sample_rate=51200.0, n_samples=8192, ranges=None,
                ringdown=False):
        """Record `n_samples` at `sample_rate` on `channels`, advancing the clock.

        Parameters
        ----------
        channels : iterable of str, optional
            Names from :data:`CHANNELS` (default: all five of TEAM.md plus none of the extras:
            "force", "accel_a", "accel_b", "accel_bar", "drive").
        sample_rate : float
            Samples per second.
        n_samples : int
            Record length.
        ranges : float or dict, optional
            Input range (V, ±) for all channels, or name → range; default 10 V.
        ringdown : bool
            The record starts when generator channel 2's output switches off from steady state:
            "accel_bar" rings down (the bar's exact linear response), "drive_bar" reads 0 and
            channel 2 is left off. Valid if channel 2 is on, or was switched off since the
            last record (the output-off trigger); otherwise the bar has already rung down
            and reads noise only.

        Returns
        -------
        volts : dict
            Name → float32 array of volts at the digitiser.
        overload : dict
            Name → bool, True if the record clipped at the range.
        """
        if channels is None:
            channels = CHANNELS[:5]
        elif isinstance(channels, str):
            channels = (channels,)
        channels = tuple(channels)
        if not channels:
            raise ValueError("`channels` is empty.")
        for name in channels:
            if name not in CHANNELS:
                raise ValueError(f"`channels`: unknown channel {name!r}; known: {CHANNELS}.")
        fs = float(sample_rate)
        if not (np.isfinite(fs) and fs > 0):
            raise ValueError(f"`sample_rate` must be > 0, got {sample_rate!r}.")
        if not isinstance(n_samples, int | np.integer) or n_samples < 1:
            raise ValueError(f"`n_samples` must be a positive int, got {n_samples!r}.")
        n = int(n_samples)
        full = self._ranges(channels, ranges)

        with self.lock:
            count = self._next_record()
            settings = [zlib.crc32(",".join(channels).encode()), n, int(bool(ringdown))]
            settings += _float_bits([fs] + [full[c] for c in channels])

            t0 = self.clock.time()
            clean = self._clean(channels, fs, n, t0, bool(ringdown))
            volts, overload = {}, {}
            key = self._noise_key(settings, count) if self.noise else None
            for name in channels:
                sensor = self.sensors[name]
                noise = sensor.noise_volts(full[name]) if self.noise else 0.0
                rng = self._noise_rng(key, name) if noise > 0 else None
                volts[name], overload[name] = digitise(clean[name], full[name], noise, rng)
            self._bar_switched_off = False  # a later ring-down would start from rest
            if ringdown:
                self.generator[2].output = False
            self.clock.sleep(n / fs)
        return volts, overload

    def _next_record(self):
        """Under the lock: bring the environment (the glove box) up to now and return the
        record's count since the generator last changed (which seeds its noise)."""
        if self.environment is not None:
            self.environment.update(self)
        if self._generator_version != self._last_version:
            self._last_version = self._generator_version
            self._records_since_change = 0
        count = self._records_since_change
        self._records_since_change += 1
        return count

    def signals(self, channels, sample_rate, n_samples, start=None, noise_scale=1.0):
        """Analog sensor volts (float64, with the sensors' own noise) over a time window.

        For instruments that digitise themselves (the oscilloscope twin). Samples are at
        ``start + k/fs`` (default: now); the clock advances to the window's end if later.
        `noise_scale` multiplies the noise (1/√N for an average of N phase-locked records).
        """
        channels = tuple(channels)
        for name in channels:
            if name not in CHANNELS:
                raise ValueError(f"`channels`: unknown channel {name!r}; known: {CHANNELS}.")
        fs, n = float(sample_rate), int(n_samples)
        if not (np.isfinite(fs) and fs > 0) or n < 1:
            raise ValueError(f"`sample_rate` and `n_samples` must be > 0, got {fs!r}, {n!r}.")
        with self.lock:
            count = self._next_record()
            now = self.clock.time()
            t0 = now if start is None else float(start)
            clean = self._clean(channels, fs, n, t0, False)
            if self.noise and noise_scale > 0:
                settings = [zlib.crc32(("scope:" + ",".join(channels)).encode()), n]
                key = self._noise_key(settings + _float_bits([fs, t0 - now]), count)
                rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(key)))
                for name in channels:  # one stream, drawn in the channels' order
                    sensor = self.sensors[name]
                    rms = sensor.noise_rms * sensor.sensitivity * noise_scale
                    if rms > 0:
                        clean[name] = clean[name] + rms * rng.standard_normal(n)
            end = t0 + n / fs
            if end > now:
                self.clock.sleep(end - now)
        return clean

    @staticmethod
    def _ranges(channels, ranges):
        if ranges is None:
            ranges = DEFAULT_RANGE
        if np.ndim(ranges) == 0 and not isinstance(ranges, dict):
            ranges = {c: ranges for c in channels}
        full = {}
        for c in channels:
            r = float(ranges.get(c, DEFAULT_RANGE))
            if not (np.isfinite(r) and r > 0):
                raise ValueError(f"`ranges`[{c!r}] must be > 0 V, got {r!r}.")
            full[c] = r
        return full

    def _drive(self, ch, fs, n, t0):
        """What generator channel `ch` outputs over the record: tones, DC level, window.

        Returns ``(tones, dc, window, end)``: tones are (ω, phasor) pairs, v = dc + Re Σ phasor
        e^(−iωt) in absolute time t, only tones below half the sample rate (the anti-alias
        filter); ``window`` is None (continuous) or a boolean mask of the samples inside the
        burst, ``end`` the burst's end time (or None).
        """
        if not ch.output:
            return [], 0.0, None, None
        w = 2 * np.pi * ch.frequency_hz
        k_max = int(np.ceil(fs / 2 / ch.frequency_hz)) - 1 if ch.frequency_hz > 0 else 0
        sign = -1.0 if ch.inverted else 1.0
        t_ref, window, end = 0.0, None, None
        if ch.burst is not None:
            cycles, start = ch.burst
            if start is None:
                return [], ch.offset_v, None, None
            end = start + cycles / ch.frequency_hz
            t = t0 + np.arange(n) / fs
            window = (t >= start) & (t < end)
            t_ref = start
        if ch.function == "SIN" and ch.phase_deg == 0 and t_ref == 0 and sign == 1:
            # v = offset + (Vpp/2) sin(ωt) = offset + Re[i Vpp/2 e^{-iωt}]
            return ([(w, 0.5j * ch.amplitude_vpp)] if k_max >= 1 else []), ch.offset_v, \
                window, end
        ks, cs, mean = harmonics(ch.function, ch.shape, k_max)
        half = 0.5 * ch.amplitude_vpp * sign
        phase = 2 * np.pi * ch.phase_deg / 360
        tones = [(k * w, half * c * np.exp(1j * (np.fmod(k * w * t_ref, 2 * np.pi) - k * phase)))
                 for k, c in zip(ks, cs, strict=True) if abs(c) > 1e-12]
        return tones, ch.offset_v + half * mean, window, end

    def _clean(self, channels, fs, n, t0, ringdown):
        """Noise-free sensor volts (float64) for each channel."""
        out = {}
        basis = {}

        def carrier(w):
            # e^{-i ω t}, t = t0 + k/fs, phase reduced in float64
            if w not in basis:
                ph0 = np.fmod(w * t0, 2 * np.pi)
                basis[w] = _carrier(ph0, w / fs, n)
            return basis[w]

        def tone_sum(tones, per_volt):
            total = None
            for w, d in tones:
                term = (d * per_volt(w) * carrier(w)).real
                total = term if total is None else total + term
            return np.zeros(n) if total is None else total

        def windowed(x, window):
            return x if window is None else np.where(window, x, 0.0)

        g1, g2 = self.generator[1], self.generator[2]
        need_cup = {"force", "accel_a", "accel_b"} & set(channels)
        if need_cup:
            tones, _, window, _ = self._drive(g1, fs, n, t0)
            for i, name in enumerate(("force", "accel_a", "accel_b")):
                if name in need_cup:
                    x = tone_sum(tones, lambda w, i=i: self.cup_response(w)[i])
                    out[name] = self.sensors[name].sensitivity * windowed(x, window)
        for name, g in (("drive", g1), ("drive_bar", g2)):
            if name in channels:
                if name == "drive_bar" and ringdown:
                    out[name] = np.zeros(n)
                    continue
                tones, dc, window, _ = self._drive(g, fs, n, t0)
                out[name] = (dc + windowed(tone_sum(tones, lambda w: 1.0), window)) \
                    if g.output else np.zeros(n)
        if "accel_bar" in channels:
            out["accel_bar"] = self.sensors["accel_bar"].sensitivity * \
                self._bar_accel(g2, fs, n, t0, ringdown, tone_sum, windowed)
        return out

    def _bar_accel(self, g2, fs, n, t0, ringdown, tone_sum, windowed):
        """The bar's acceleration, m/s²: steady state, output-off ring-down or burst."""
        w2 = 2 * np.pi * g2.frequency_hz
        if ringdown:  # the output-off trigger (a sine switched off at the record's start)
            active = g2.function == "SIN" and g2.frequency_hz < fs / 2
            if active and (g2.output or self._bar_switched_off):
                ph0 = np.fmod(w2 * t0, 2 * np.pi)
                d = 0.5j * g2.amplitude_vpp * np.exp(-1j * ph0)  # drive referred to τ = 0
                return self.bar.ringdown(w2, d, fs, n)
            return np.zeros(n)
        tones, _, window, end = self._drive(g2, fs, n, t0)
        x = windowed(tone_sum(tones, self.bar.accel_per_volt), window)
        if end is not None and end < t0 + n / fs:
            # free decay from the burst's end (the burst is long enough to reach steady state;
            # its end is taken at the nearest sample)
            k_end = int(round((end - t0) * fs))
            skip = max(-k_end, 0)
            length = n - max(k_end, 0) + skip
            if length <= _MAX_RINGDOWN_SAMPLES:
                decay = np.zeros(length)
                for w, d in tones:
                    decay += self.bar.ringdown(w, d * np.exp(-1j * np.fmod(w * end, 2 * np.pi)),
                                               fs, length)
                x = x.copy()
                x[max(k_end, 0):] += decay[skip:]
        return x

    def __repr__(self):
        return f"<Lab seed={self.seed} medium={getattr(self.medium, 'name', None)!r}>"
