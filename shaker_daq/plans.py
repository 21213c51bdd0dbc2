"""Frequency plans as data, separate from their execution (STYLE.md item 6).

A plan says *which* frequencies to visit; an engine (:mod:`shaker_daq.engine`) visits them.
Every plan answers the same two questions:

``plan.initial()``
    the first batch of frequencies (Hz), as an array;
``plan.next(freq_hz, response)``
    given every point measured so far (frequencies and complex responses, in measurement order),
    the next batch; an empty array means the plan is finished.

Static plans (:class:`LinearPlan`, :class:`LogPlan`, :class:`ListPlan`) return all their points
at once and nothing afterwards. :class:`AdaptivePlan` does a coarse pass, then refines around each
resonance of P ∝ |a|²/ω² (paper §`sec:resbar`, Eq. `power`) until its half-power width holds at least
``points_per_width`` points. The refinement depends only on the data, so replaying stored points
through :meth:`Plan.next` regenerates the same batches (this is how ``resume`` continues an
adaptive run).

Plans validate their arguments on construction and against the generator's frequency range with
:meth:`Plan.check_range`, both before any instrument is touched; they serialise to a plain dict
(:meth:`Plan.to_dict`, stored in the data file) and back (:func:`plan_from_dict`).

Examples
--------
>>> plan = LinearPlan(100.0, 200.0, 3)
>>> list(plan)
[100.0, 150.0, 200.0]
>>> plan_from_dict(plan.to_dict()) == plan
True
"""

import math

import numpy as np

from analysis.resonances import peaks as power_peaks
from instruments.generator import FREQUENCY_RANGE

__all__ = [
    "Plan",
    "LinearPlan",
    "LogPlan",
    "ListPlan",
    "AdaptivePlan",
    "plan_from_dict",
    "make_plan",
    "GENERATOR_RANGE_HZ",
]

#: The generator's sine range (Hz), declared once by its driver.
GENERATOR_RANGE_HZ = FREQUENCY_RANGE


def _number(name, value):
    """`value` as a finite float, or ValueError naming `name`."""
    if isinstance(value, bool):
        raise ValueError(f"`{name}` must be a number, got {value!r}.")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number, got {value!r}.") from None
    if math.isnan(out):
        raise ValueError(f"`{name}` is NaN; give a frequency in Hz.")
    if math.isinf(out):
        raise ValueError(f"`{name}` must be finite, got {out}.")
    return out


def _frequency(name, value):
    out = _number(name, value)
    if out <= 0:
        raise ValueError(f"`{name}` must be a positive frequency in Hz, got {out:g}.")
    return out


#: Largest number of points of a plan: one record per point (≥ ~10 ms each), so a million
#: points is hours of measurement; beyond that a mistyped count would only exhaust memory.
MAX_POINTS = 1_000_000


def _count(name, value, minimum, maximum=None):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ValueError(f"`{name}` must be an integer, got {value!r}.")
    value = int(value)
    if value < minimum:
        raise ValueError(f"`{name}` must be at least {minimum}, got {value}.")
    if maximum is not None and value > maximum:
        raise ValueError(f"`{name}` = {value} is more than {maximum} points; split the band, "
                         "use a coarser step or an adaptive plan.")
    return value


def _start_stop(start_hz, stop_hz):
    start = _frequency("start_hz", start_hz)
    stop = _frequency("stop_hz", stop_hz)
    if start >= stop:
        raise ValueError(
            f"`start_hz` ({start:g} Hz) must be less than `stop_hz` ({stop:g} Hz)."
        )
    return start, stop


class Plan:
    """Base class: a frequency plan. Subclasses set `kind` and `_fields`."""

    kind = ""
    _fields = ()

    def initial(self):
        """Return the first batch of frequencies (Hz)."""
        raise NotImplementedError

    def next(self, freq_hz, response):
        """Return the next batch given every point so far (empty: the plan is finished)."""
        return np.empty(0)

    @property
    def bounds(self):
        """(lowest, highest) frequency the plan may visit, in Hz."""
        raise NotImplementedError

    @property
    def estimated_points(self):
        """Number of points the plan is expected to take (exact for static plans)."""
        return len(self.initial())

    def check_range(self, f_min_hz=None, f_max_hz=None):
        """Raise ValueError unless every frequency lies in [`f_min_hz`, `f_max_hz`].

        Defaults to :data:`GENERATOR_RANGE_HZ`. Returns the plan, for chaining.
        """
        lo_lim, hi_lim = GENERATOR_RANGE_HZ
        lo_lim = lo_lim if f_min_hz is None else float(f_min_hz)
        hi_lim = hi_lim if f_max_hz is None else float(f_max_hz)
        lo, hi = self.bounds
        if lo < lo_lim or hi > hi_lim:
            raise ValueError(
                f"{self.kind} plan spans {lo:g}–{hi:g} Hz, outside the generator's range "
                f"{lo_lim:g}–{hi_lim:g} Hz; choose start/stop inside that range."
            )
        return self

    def run(self, measure):
        """Visit the plan with ``measure(f_hz) -> complex``; return (freq_hz, response) arrays.

        A convenience for tests and scripts; procedures drive :meth:`initial` / :meth:`next`
        themselves so that they can store, pause and resume.
        """
        freqs, resp = [], []
        batch = self.initial()
        while len(batch):
            for f in batch:
                freqs.append(float(f))
                resp.append(measure(float(f)))
            batch = self.next(np.asarray(freqs), np.asarray(resp))
        return np.asarray(freqs), np.asarray(resp)

    def to_dict(self):
        """The plan as a plain dict (JSON- and TOML-friendly); inverse of :func:`plan_from_dict`."""
        out = {"kind": self.kind}
        for name in self._fields:
            value = getattr(self, name)
            out[name] = [float(v) for v in value] if isinstance(value, np.ndarray) else value
        return out

    def __iter__(self):
        return iter(float(f) for f in self.initial())

    def __eq__(self, other):
        return type(self) is type(other) and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(repr(self))

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items() if k != "kind")
        return f"{type(self).__name__}({args})"


class LinearPlan(Plan):
    """`points` equally spaced frequencies from `start_hz` to `stop_hz` inclusive.

    Parameters
    ----------
    start_hz, stop_hz : float
        Positive, finite, ``start_hz < stop_hz``.
    points : int
        At least 2.
    """

    kind = "lin"
    _fields = ("start_hz", "stop_hz", "points")

    def __init__(self, start_hz, stop_hz, points):
        self.start_hz, self.stop_hz = _start_stop(start_hz, stop_hz)
        self.points = _count("points", points, 2, MAX_POINTS)

    @classmethod
    def from_step(cls, start_hz, stop_hz, step_hz):
        """The plan with spacing `step_hz` (the stop is included when it falls on the grid)."""
        start, stop = _start_stop(start_hz, stop_hz)
        step = _number("step_hz", step_hz)
        if step <= 0:
            raise ValueError(f"`step_hz` must be positive, got {step:g}.")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        if n > MAX_POINTS:
            raise ValueError(f"`step_hz` = {step:g} Hz gives {n} points over {start:g}–{stop:g} "
                             f"Hz, more than {MAX_POINTS}; use a coarser step or an adaptive "
                             "plan.")
        if n < 2:
            raise ValueError(f"`step_hz` ({step:g} Hz) is wider than the span {stop - start:g} Hz.")
        return cls(start, start + (n - 1) * step, n)

    def initial(self):
        return np.linspace(self.start_hz, self.stop_hz, self.points)

    @property
    def bounds(self):
        return self.start_hz, self.stop_hz


class LogPlan(LinearPlan):
    """`points` logarithmically spaced frequencies from `start_hz` to `stop_hz` inclusive."""

    kind = "log"

    def initial(self):
        return np.geomspace(self.start_hz, self.stop_hz, self.points)


class ListPlan(Plan):
    """An explicit list of frequencies (Hz), visited in the order given.

    Parameters
    ----------
    frequencies_hz : sequence of float
        Non-empty, positive, finite, no duplicates.
    """

    kind = "list"
    _fields = ("frequencies_hz",)

    def __init__(self, frequencies_hz):
        values = list(np.atleast_1d(np.asarray(frequencies_hz, dtype=object)).ravel())
        if not values:
            raise ValueError("`frequencies_hz` is empty; give at least one frequency.")
        freqs = np.array([_frequency(f"frequencies_hz[{i}]", v) for i, v in enumerate(values)])
        if len(np.unique(freqs)) != len(freqs):
            raise ValueError("`frequencies_hz` has duplicate values.")
        self.frequencies_hz = [float(f) for f in freqs]

    def initial(self):
        return np.asarray(self.frequencies_hz, dtype=float)

    @property
    def bounds(self):
        return min(self.frequencies_hz), max(self.frequencies_hz)


class AdaptivePlan(Plan):
    """Coarse pass, then refinement around each resonance until it is resolved.

    The coarse pass is `coarse_points` equally spaced frequencies over [`start_hz`, `stop_hz`].
    After each pass the peaks of P = |r|²/f² (paper §`sec:resbar`, P ∝ |a|²/ω²) are located;
    a peak is resolved when its half-power band [f₁, f₂] holds at least `points_per_width`
    measured points. For each unresolved peak a grid of spacing ≈ width/(`points_per_width`+1)
    is added over ``span_widths`` widths around it. The width of a peak seen by only a few
    points comes from the quadratic through 1/P at the three samples about the maximum (exact
    for a single Lorentzian line). Stops after `max_rounds` refinements or `max_points` points.

    Parameters
    ----------
    start_hz, stop_hz : float
        The band; positive, ``start_hz < stop_hz``.
    coarse_points : int
        Points of the coarse pass (≥ 5).
    points_per_width : int
        Points wanted inside each half-power width (≥ 3; the issue asks for 10).
    span_widths : float
        Width of the refined window in half-power widths (≥ 1).
    prominence : float
        Peaks whose prominence is below this fraction of max P are ignored (0 < p < 1).
    max_rounds, max_points : int
        Limits on refinement passes and on the total number of points.
    """

    kind = "adaptive"
    _fields = ("start_hz", "stop_hz", "coarse_points", "points_per_width", "span_widths",
               "prominence", "max_rounds", "max_points")

    def __init__(self, start_hz, stop_hz, coarse_points=101, points_per_width=10,
                 span_widths=3.0, prominence=0.02, max_rounds=6, max_points=2000):
        self.start_hz, self.stop_hz = _start_stop(start_hz, stop_hz)
        self.coarse_points = _count("coarse_points", coarse_points, 5, MAX_POINTS)
        self.points_per_width = _count("points_per_width", points_per_width, 3)
        self.span_widths = _number("span_widths", span_widths)
        if self.span_widths < 1:
            raise ValueError(f"`span_widths` must be at least 1, got {self.span_widths:g}.")
        self.prominence = _number("prominence", prominence)
        if not 0 < self.prominence < 1:
            raise ValueError(f"`prominence` must lie in (0, 1), got {self.prominence:g}.")
        self.max_rounds = _count("max_rounds", max_rounds, 0)
        self.max_points = _count("max_points", max_points, self.coarse_points, MAX_POINTS)
        self._rounds = 0

    def initial(self):
        self._rounds = 0
        return np.linspace(self.start_hz, self.stop_hz, self.coarse_points)

    @property
    def bounds(self):
        return self.start_hz, self.stop_hz

    @property
    def estimated_points(self):
        return self.coarse_points + int(2 * self.span_widths * (self.points_per_width + 1))

    # -- refinement --------------------------------------------------------------------------
    def peaks(self, freq_hz, response):
        """Analyse the data so far: a list of dicts (f0, width, f1, f2, inside, resolved, p),
        from the one peak description of :func:`analysis.resonances.peaks`."""
        return [{"f0": d.f_hz, "width": d.width_hz, "f1": d.f_low_hz, "f2": d.f_high_hz,
                 "inside": d.inside, "resolved": d.inside >= self.points_per_width,
                 "p": d.p_peak}
                for d in power_peaks(freq_hz, response, prominence=self.prominence)]

    def next(self, freq_hz, response):
        """The next refinement batch (see the class docstring); empty when every peak is resolved.

        Stateful only through the count of refinement rounds, reset by :meth:`initial`; calling
        ``initial()`` then ``next()`` at the same batch boundaries replays a run exactly.
        """
        f = np.asarray(freq_hz, dtype=float)
        n = len(f)
        if n < self.coarse_points or n >= self.max_points or self._rounds >= self.max_rounds:
            return np.empty(0)
        existing = np.sort(f)
        kept = []
        for d in self.peaks(f, response):
            if d["resolved"] or not d["width"] > 0:
                continue
            step = d["width"] / (self.points_per_width + 1)
            m = int(math.ceil(0.5 * self.span_widths * d["width"] / step))
            for x in d["f0"] + step * np.arange(-m, m + 1):
                if not self.start_hz <= x <= self.stop_hz:
                    continue
                near = np.min(np.abs(existing - x))
                if near < 0.3 * step or any(abs(x - y) < 0.3 * step for y in kept):
                    continue
                kept.append(float(x))
        kept = sorted(kept)[: self.max_points - n]
        if not kept:
            return np.empty(0)
        self._rounds += 1
        return np.asarray(kept)


_KINDS = {cls.kind: cls for cls in (LinearPlan, LogPlan, ListPlan, AdaptivePlan)}


def plan_from_dict(data):
    """Rebuild a plan from :meth:`Plan.to_dict` output (validating it again)."""
    data = dict(data)
    kind = data.pop("kind", None)
    if kind not in _KINDS:
        raise ValueError(f"unknown plan kind {kind!r}; expected one of {sorted(_KINDS)}.")
    return _KINDS[kind](**data)


def make_plan(kind, start_hz=None, stop_hz=None, points=None, *, frequencies_hz=None,
              step_hz=None, **options):
    """Build a plan from CLI-style arguments: `kind` in {lin, log, list, adaptive}."""
    if kind == "lin":
        if step_hz is not None and points is None:
            return LinearPlan.from_step(start_hz, stop_hz, step_hz)
        return LinearPlan(start_hz, stop_hz, 0 if points is None else points)
    if kind == "log":
        return LogPlan(start_hz, stop_hz, 0 if points is None else points)
    if kind == "list":
        return ListPlan([] if frequencies_hz is None else frequencies_hz)
    if kind == "adaptive":
        if points is not None:
            options.setdefault("coarse_points", points)
        return AdaptivePlan(start_hz, stop_hz, **options)
    raise ValueError(f"`plan` must be one of lin, log, list, adaptive; got {kind!r}.")
