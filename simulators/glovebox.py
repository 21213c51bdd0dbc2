"""The sealed glove box of §`sec:granmdehum`: humidity set by a pan of salt-saturated solution
or a desiccant, followed by the cup's and the bar's cavities.

Box air (well mixed by the fan, isothermal at T = 26.5 °C, so vapour pressure ∝ RH):

    dH/dt = (H_s − H)/τ_s + (H_room − H)/τ_leak,

H_s the source's equilibrium humidity (:func:`analysis.salts.saturated_salt_humidity`, Greenspan
1977), τ_s the pan's exchange time, τ_leak the exchange with the room through gloves and
seals. The box therefore settles at H_∞ = (H_s/τ_s + H_room/τ_leak)/(1/τ_s + 1/τ_leak), a few
per cent of the way from the salt to the room — which is how K₂CO₃ (43.2 %), NaCl (75.2 %) and
KNO₃ (93.2 %) read 43 %, 73 % and 90 % in the paper's box. A swap of solutions opens the box
for `swap_s`: the pan is out and the air relaxes toward the room's with τ_open — the
transient dip the paper calls an artefact of its procedure. Each segment is an exponential,
so H(t) is exact.

Each cavity's grains see the box air through their open top and the pores:
dH_c/dt = (H − H_c)/τ_c, with τ_cup < τ_bar (the paper: the cup equilibrates faster than the
bar); solved exactly segment by segment.

:class:`GloveBoxScene` puts the cup and the bar of the virtual rig in the box: their contacts
follow :func:`analysis.humidity.contact_history` driven by each cavity's humidity, and the lab's
media are refreshed from them as the lab clock runs.

Times are seconds (the lab clock's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.humidity import PAPER_CONTACTS, ContactLaw, contact_history
from analysis.paper import TEMPERATURE_C
from analysis.salts import PAPER_DURATION_H, PAPER_SCHEDULE_H, saturated_salt_humidity
from simulators.media import EmptyMedium, HumidGranular

__all__ = ["GloveBox", "GloveBoxScene", "HOUR", "CAVITY_TIME_CONSTANTS", "paper_glovebox",
           "make_scene"]

HOUR = 3600.0
#: Vapour equilibration time of the grains in each cavity, s (assumed: the bar's cavity is
#: deeper in the box's still air and under the bar; the paper says only that the cup is
#: faster).
CAVITY_TIME_CONSTANTS = {"cup": 1.0 * HOUR, "bar": 3.0 * HOUR}


@dataclass(frozen=True)
class _Segment:
    start: float      # s
    target: float     # H_∞ of the segment
    tau: float        # s
    h0: float         # box H at `start`


class GloveBox:
    """Humidity of the box and of its two cavities against time, from a schedule of sources.

    Parameters
    ----------
    schedule : sequence of (float, str)
        ``(time_s, source)`` in increasing time, source a salt of
        :data:`analysis.salts.SALTS` or ``"desiccant"``; the first at t = 0 is in place and
        the box (and the cavities) at its steady state when the clock starts.
    temperature_c : float
        Box temperature (the paper's 26.5 °C).
    room_humidity : float
        RH of the room outside the box (fraction; the lab is air-conditioned).
    tau_source_s, tau_leak_s : float
        Exchange times with the pan (desiccant alike) and with the room, s.
    swap_s : float
        Time the box stays open during a swap, s (0: no artefact).
    tau_open_s : float
        Exchange time with the room while open, s.
    tau_cavity_s : dict, optional
        ``{"cup": τ_cup, "bar": τ_bar}``, s (default :data:`CAVITY_TIME_CONSTANTS`).
    """

    def __init__(self, schedule, *, temperature_c=TEMPERATURE_C, room_humidity=0.40,
                 tau_source_s=1.5 * HOUR, tau_leak_s=25.0 * HOUR, swap_s=1200.0,
                 tau_open_s=600.0, tau_cavity_s=None):
        steps = [(float(t), str(src)) for t, src in schedule]
        if not steps:
            raise ValueError("`schedule` is empty.")
        times = np.array([t for t, _ in steps])
        if times[0] != 0 or np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
            raise ValueError("`schedule` times must start at 0 s and increase strictly, got "
                             f"{times.tolist()}.")
        for name, v in (("room_humidity", room_humidity),):
            if not 0 < v < 1:
                raise ValueError(f"`{name}` must be a fraction in (0, 1), got {v!r}.")
        for name, v in (("tau_source_s", tau_source_s), ("tau_leak_s", tau_leak_s),
                        ("tau_open_s", tau_open_s)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"`{name}` must be > 0 s, got {v!r}.")
        if not (np.isfinite(swap_s) and swap_s >= 0):
            raise ValueError(f"`swap_s` must be >= 0 s, got {swap_s!r}.")
        if swap_s > 0 and np.any(np.diff(times) <= swap_s):
            raise ValueError("schedule steps must be further apart than `swap_s`.")
        self.schedule = steps
        self.temperature_c = float(temperature_c)
        self.room_humidity = float(room_humidity)
        self.tau_source_s, self.tau_leak_s = float(tau_source_s), float(tau_leak_s)
        self.swap_s, self.tau_open_s = float(swap_s), float(tau_open_s)
        taus = dict(CAVITY_TIME_CONSTANTS, **(tau_cavity_s or {}))
        for k, v in taus.items():
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"`tau_cavity_s[{k!r}]` must be > 0 s, got {v!r}.")
        self.tau_cavity_s = taus
        self.sources = {src: saturated_salt_humidity(src, self.temperature_c)
                        for _, src in steps}
        self._segments = self._build()
        self._starts = np.array([s.start for s in self._segments])
        self._cavity_h0 = {c: self._cavity_starts(tau) for c, tau in taus.items()}

    # ---- box ---------------------------------------------------------------------------
    def steady_humidity(self, source):
        """H_∞ of the closed box over `source` (fraction)."""
        hs = saturated_salt_humidity(source, self.temperature_c)
        gs, gl = 1 / self.tau_source_s, 1 / self.tau_leak_s
        return (hs * gs + self.room_humidity * gl) / (gs + gl)

    def _build(self):
        tau_closed = 1 / (1 / self.tau_source_s + 1 / self.tau_leak_s)
        tau_open = 1 / (1 / self.tau_open_s + 1 / self.tau_leak_s)
        segs = []
        h = self.steady_humidity(self.schedule[0][1])
        for k, (t, src) in enumerate(self.schedule):
            if k > 0 and self.swap_s > 0:
                segs.append(_Segment(t, self.room_humidity, tau_open, h))
                h = _relax(h, self.room_humidity, tau_open, self.swap_s)
                t = t + self.swap_s
            target = self.steady_humidity(src)
            segs.append(_Segment(t, target, tau_closed, h))
            if k + 1 < len(self.schedule):
                h = _relax(h, target, tau_closed, self.schedule[k + 1][0] - t)
        return segs

    def source_at(self, t_s):
        """The source in place at time `t_s` (None while the box is open for a swap)."""
        t = float(t_s)
        k = max(0, int(np.searchsorted([s for s, _ in self.schedule], t, side="right")) - 1)
        start, src = self.schedule[k]
        if k > 0 and t < start + self.swap_s:
            return None
        return src

    def humidity(self, t_s):
        """Box RH (fraction) at time(s) `t_s` (s ≥ 0)."""
        t, scalar = self._times(t_s)
        k = np.searchsorted(self._starts, t, side="right") - 1
        seg = [self._segments[i] for i in k]
        start = np.array([s.start for s in seg])
        target = np.array([s.target for s in seg])
        tau = np.array([s.tau for s in seg])
        h0 = np.array([s.h0 for s in seg])
        out = target + (h0 - target) * np.exp(-(t - start) / tau)
        return float(out[0]) if scalar else out

    # ---- cavities ----------------------------------------------------------------------
    def _cavity_starts(self, tau_c):
        h = [self._segments[0].h0]
        for a, b in zip(self._segments[:-1], self._segments[1:], strict=True):
            h.append(_filtered(a, h[-1], tau_c, b.start - a.start))
        return np.array(h)

    def cavity_humidity(self, cavity, t_s):
        """RH (fraction) the grains of `cavity` ("cup" or "bar") see at time(s) `t_s`."""
        if cavity not in self.tau_cavity_s:
            raise ValueError(f"`cavity` must be one of {sorted(self.tau_cavity_s)}, got "
                             f"{cavity!r}.")
        t, scalar = self._times(t_s)
        tau_c = self.tau_cavity_s[cavity]
        k = np.searchsorted(self._starts, t, side="right") - 1
        out = np.array([_filtered(self._segments[i], self._cavity_h0[cavity][i], tau_c,
                                  ti - self._segments[i].start) for i, ti in zip(k, t,
                                                                                 strict=True)])
        return float(out[0]) if scalar else out

    @staticmethod
    def _times(t_s):
        t = np.asarray(t_s, dtype=float)
        if t.size == 0 or not np.all(np.isfinite(t)) or np.any(t < 0):
            raise ValueError("`t_s` must be finite and >= 0.")
        return np.atleast_1d(t).ravel(), t.ndim == 0

    def describe(self):
        """Parameters as a plain dict (for a run file)."""
        return {"schedule": [[t, s] for t, s in self.schedule],
                "temperature_c": self.temperature_c, "room_humidity": self.room_humidity,
                "tau_source_s": self.tau_source_s, "tau_leak_s": self.tau_leak_s,
                "swap_s": self.swap_s, "tau_open_s": self.tau_open_s,
                "tau_cavity_s": dict(self.tau_cavity_s),
                "source_humidity": dict(self.sources)}

    def __repr__(self):
        return f"<GloveBox {len(self.schedule)} steps, T={self.temperature_c} °C>"


def _relax(h0, target, tau, dt):
    return target + (h0 - target) * np.exp(-dt / tau)


def _filtered(seg, c0, tau_c, s):
    """Cavity humidity s after the start of box segment `seg`, from c0 at its start.

    Box: H = a + b e^(−s/τ₁); cavity: dc/ds = (H − c)/τ_c, exactly
    c = a + B e^(−s/τ₁) + (c0 − a − B) e^(−s/τ_c), B = bτ₁/(τ₁ − τ_c)
    (→ a + b (s/τ_c) e^(−s/τ_c) + (c0 − a) e^(−s/τ_c) when τ₁ = τ_c).
    """
    a, b, t1 = seg.target, seg.h0 - seg.target, seg.tau
    if abs(t1 - tau_c) < 1e-9 * tau_c:
        return a + (b * s / tau_c + c0 - a) * np.exp(-s / tau_c)
    B = b * t1 / (t1 - tau_c)
    return a + B * np.exp(-s / t1) + (c0 - a - B) * np.exp(-s / tau_c)


def paper_glovebox(**params):
    """The box with the paper's schedule (:data:`analysis.salts.PAPER_SCHEDULE_H`)."""
    return GloveBox([(t * HOUR, src) for t, src in PAPER_SCHEDULE_H], **params)


class GloveBoxScene:
    """The cup and the bar of the virtual rig inside a :class:`GloveBox`.

    The contact state of each cavity is integrated once over ``[0, duration_s]`` (step
    `step_s`) and read at the lab clock's time, rounded down to `refresh_s`: a measurement
    shorter than that sees one medium (the contacts change over hours), and the lab's caches
    stay valid within it. A run resumed at the same virtual time sees the same media.

    Parameters
    ----------
    box : GloveBox, optional
        Default :func:`paper_glovebox`.
    law : ContactLaw, optional
        Default :data:`analysis.humidity.PAPER_CONTACTS`.
    duration_s : float
        Length of the precomputed history (the clock must stay inside it).
    step_s, refresh_s : float
        Integration step and media refresh interval, s.
    medium : dict, optional
        Keywords of :class:`simulators.media.HumidGranular` (``dry_sound_speed``, ...).
    """

    def __init__(self, box=None, law=None, *, duration_s=PAPER_DURATION_H * HOUR + 6 * HOUR,
                 step_s=60.0, refresh_s=300.0, medium=None):
        self.box = paper_glovebox() if box is None else box
        self.law = PAPER_CONTACTS if law is None else law
        if not isinstance(self.law, ContactLaw):
            raise ValueError(f"`law` must be a ContactLaw, got {type(law).__name__}.")
        for name, v in (("duration_s", duration_s), ("step_s", step_s),
                        ("refresh_s", refresh_s)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"`{name}` must be > 0 s, got {v!r}.")
        self.duration_s, self.refresh_s = float(duration_s), float(refresh_s)
        self.medium_params = dict(medium or {})
        t = np.arange(0.0, self.duration_s + step_s, float(step_s))
        self.history = {c: contact_history(self.law, t, self.box.cavity_humidity(c, t))
                        for c in ("cup", "bar")}
        self._key = None
        self._media = None
        self.model = None

    def use(self, model):
        """Make the media from `model` (``model.medium(contacts)``, e.g. a
        :class:`simulators.dem.humid.HumidDEM`) instead of the continuum `HumidGranular`."""
        if not callable(getattr(model, "medium", None)):
            raise ValueError(f"`model` must have a .medium(contacts) method, got {model!r}.")
        self.model = model
        self._key = None

    def contacts(self, cavity, t_s):
        """Contact properties of `cavity` ("cup" or "bar") at time `t_s`."""
        if not 0 <= t_s <= self.duration_s:
            raise ValueError(f"time {t_s:g} s is outside the glove box's history "
                             f"[0, {self.duration_s:g}] s.")
        return self.law.properties(self.history[cavity].at(t_s))

    def media(self, t_s):
        """(cup medium, bar medium) at time `t_s`, rounded down to the refresh interval."""
        key = int(np.floor(float(t_s) / self.refresh_s))
        if key != self._key:
            tq = min(key * self.refresh_s, self.duration_s)
            make = self.model.medium if self.model is not None else \
                (lambda c: HumidGranular(c, **self.medium_params))
            self._media = tuple(make(self.contacts(c, tq)) for c in ("cup", "bar"))
            self._key = key
        return self._media

    def update(self, lab):
        """Give the lab the media of its clock's time (an emptied cavity stays empty)."""
        if isinstance(lab.medium, EmptyMedium):
            return
        cup, bar = self.media(lab.clock.time())
        if lab.medium is not cup or lab.bar.medium is not bar:
            lab.set_medium(cup, bar_medium=bar)

    def describe(self):
        """Parameters as a plain dict (for a run file)."""
        from dataclasses import asdict

        out = {"box": self.box.describe(), "contacts": asdict(self.law),
               "medium": dict(self.medium_params), "refresh_s": self.refresh_s}
        if self.model is not None:
            out["model"] = repr(self.model)
        return out


def make_scene(spec):
    """A :class:`GloveBoxScene` from `spec`: ``"paper"``, a scene, or a dict (JSON-able).

    A dict takes ``schedule_h`` (list of ``[hour, source]``, default the paper's),
    ``duration_h``, the keywords of :class:`GloveBox` (``room_humidity``, ``tau_source_s``,
    ...) and ``contacts`` (keywords of :class:`analysis.humidity.ContactLaw`).
    """
    if isinstance(spec, GloveBoxScene):
        return spec
    if spec == "paper" or spec is True:
        return GloveBoxScene()
    if not isinstance(spec, dict):
        raise ValueError(f"`glovebox` must be 'paper', a dict or a GloveBoxScene, got {spec!r}.")
    spec = dict(spec)
    schedule = spec.pop("schedule_h", PAPER_SCHEDULE_H)
    duration_h = float(spec.pop("duration_h", max(PAPER_DURATION_H, schedule[-1][0] + 20)))
    law = ContactLaw(**spec.pop("contacts", {}))
    medium = spec.pop("medium", None)
    scene_kw = {k: spec.pop(k) for k in ("step_s", "refresh_s") if k in spec}
    try:
        box = GloveBox([(float(t) * HOUR, src) for t, src in schedule], **spec)
    except TypeError as exc:
        raise ValueError(f"bad glove-box parameters: {exc}") from None
    return GloveBoxScene(box, law, duration_s=duration_h * HOUR + 6 * HOUR, medium=medium,
                         **scene_kw)
