"""Humidity-mediated grain contacts (§`sec:granmdehum`, §`sec:conclusions`): one contact law for
every medium.

Per contact, driven by the relative humidity H(t) its cavity sees (T = 26.5 °C):

- **adsorbed film** θ(H): water layers on the grain surface, the GAB isotherm
  θ = c k H/((1 − kH)(1 − kH + c k H)) (Guggenheim–Anderson–de Boer), film thickness
  t = θ t₁ (t₁ the thickness of a monolayer), reached with the time constant τ_film;
- **capillary condensation** in the asperity gaps (10–20 nm, Fig. `surface_roughness`): a slit
  of width g fills once its core, g − 2t, is narrower than the Kelvin radius r_m of Eq.
  `Kelvin` (a cylindrical meniscus of radius g/2: g_c = r_m + 2t). Gaps inside a contact are
  spread as a Gaussian of mean ḡ and width σ_g (truncated at 0), so the wetted fraction in
  equilibrium is w_eq(H) = P(g < g_c(H));
- **log-time filling** (Ref. Hsu): each gap fills with its own time, the times spread
  log-uniformly over [τ_min, τ_max]; w = mean of `N_MODES` populations each relaxing toward
  w_eq at its rate, so at constant H, w approaches w_eq as ln t for τ_min ≪ t ≪ τ_max;
- **contact stiffness** relative to the first dry contact,
  k/k₀ = 1 + A_θ min(θ, θ_ref)^m exp(−max(θ − θ_ref, 0)/δθ) + A_w w: surface forces of the
  structured film (the first θ_ref layers), screened by liquid water beyond them (hydration
  forces decay over about a molecular layer, δθ), and the Laplace pull of the condensate;
- **film damping** of the wetted part, the contact's loss tangent η = η₀ + B (θ/θ_ref)^n (a
  sheared film dissipates once it is thicker than the one or two structured layers next to the
  solid: steep in θ);
- **solid contact**: a wetted gap that dries pulls its asperities together (the tissue-paper
  picture of §`sec:granmdehum`, after D'Amour *et al.*): in each population j the fraction
  of contacts in solid-on-solid contact is s_j = max over the past of
  1 − (1 − s₀) exp(−κ_s ŵ_j (1 − w_j/ŵ_j)^p), ŵ_j the wettest it has been — it grows only
  as a wetted population dries out (p = `CRUSH_EXPONENT`), and keeps what it reached (irreversible); s = mean of s_j. A
  solid contact has stiffness K_s k₀ and loss η_s + B (θ/θ_ref)^n.

`ContactLaw` holds the parameters (which are fitted to the paper's targets and which follow is
stated in `PAPER_CONTACTS`); :func:`contact_history` integrates the state over a humidity
history; :meth:`ContactLaw.properties` gives the stiffness and loss of both populations.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import special

from analysis.contacts import kelvin_radius
from analysis.paper import TEMPERATURE_C

__all__ = ["ContactLaw", "ContactState", "PAPER_CONTACTS", "FITTED", "FOLLOWS", "adsorbed_layers",
           "condensation_gap", "wetted_fraction", "contact_history", "N_MODES"]

#: Populations of gaps (log-uniform filling times) in the log-time kernel.
N_MODES = 16
#: The meniscus crushes asperities as it finally evaporates: the drying of a population that
#: has gone from ŵ to w counts as ŵ (1 − w/ŵ)^p (a half-dried one a sixteenth of a dry one).
CRUSH_EXPONENT = 4
#: Smallest humidity the Kelvin radius is evaluated at (below it nothing condenses).
_H_FLOOR = 1e-6


@dataclass(frozen=True)
class ContactLaw:
    """Parameters of the humidity-mediated contact law (SI; lengths in m, times in s).

    See the module docstring for the formulas; `FITTED` lists the parameters calibrated
    once on the paper's targets, the rest follow from the cited sources.
    """

    temperature_c: float = TEMPERATURE_C
    gab_c: float = 10.0
    gab_k: float = 0.75
    monolayer: float = 0.28e-9
    gap_mean: float = 15e-9
    gap_std: float = 5e-9
    tau_film: float = 600.0
    tau_min: float = 360.0
    tau_max: float = 3.6e5
    stiffening_film: float = 0.0834
    stiffening_exponent: float = 4.21
    stiffening_bridge: float = 1.41
    screening: float = 0.5
    damping_dry: float = 0.0540
    damping_film: float = 0.154
    damping_exponent: float = 3.95
    theta_ref: float = 2.0
    solid_initial: float = 0.08
    solid_gain: float = 30.0
    solid_stiffness: float = 4.72
    solid_damping: float = 0.00415

    def __post_init__(self):
        for name, value in asdict(self).items():
            if not np.isfinite(value):
                raise ValueError(f"`{name}` must be finite, got {value!r}.")
        positive = ("gab_c", "monolayer", "gap_mean", "gap_std", "tau_film", "tau_min",
                    "theta_ref", "solid_stiffness", "damping_exponent", "stiffening_exponent",
                    "screening")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"`{name}` must be > 0, got {getattr(self, name)!r}.")
        if not 0 < self.gab_k < 1:
            raise ValueError(f"`gab_k` must lie in (0, 1), got {self.gab_k!r}.")
        if self.tau_max <= self.tau_min:
            raise ValueError("`tau_max` must exceed `tau_min`.")
        if not 0 <= self.solid_initial < 1:
            raise ValueError(f"`solid_initial` must lie in [0, 1), got {self.solid_initial!r}.")
        for name in ("stiffening_film", "stiffening_bridge", "damping_dry", "damping_film",
                     "solid_gain", "solid_damping"):
            if getattr(self, name) < 0:
                raise ValueError(f"`{name}` must be >= 0, got {getattr(self, name)!r}.")

    @property
    def mode_times(self):
        """Filling times of the `N_MODES` gap populations, log-uniform on [τ_min, τ_max] (s)."""
        edges = np.geomspace(self.tau_min, self.tau_max, N_MODES + 1)
        return np.sqrt(edges[:-1] * edges[1:])

    def film(self, humidity):
        """Adsorbed layers θ(H) (GAB isotherm)."""
        return adsorbed_layers(humidity, self.gab_c, self.gab_k)

    def wetted_equilibrium(self, humidity):
        """w_eq(H): fraction of the gaps filled by capillary condensation in equilibrium."""
        g_c = condensation_gap(humidity, self.monolayer * self.film(humidity),
                               self.temperature_c)
        return wetted_fraction(g_c, self.gap_mean, self.gap_std)

    def surface_force(self, theta):
        """Relative surface-force stiffening of a film of θ layers: min(θ, θ_ref)^m, screened
        as exp(−(θ − θ_ref)/δθ) by liquid water beyond the structured layers."""
        theta = np.asarray(theta, float)
        return np.minimum(theta, self.theta_ref) ** self.stiffening_exponent \
            * np.exp(-np.maximum(theta - self.theta_ref, 0.0) / self.screening)

    def properties(self, state):
        """Stiffness (relative to the first dry contact) and loss tangent of both populations.

        Returns
        -------
        dict
            ``"solid_fraction"`` s, ``"stiffness"`` k/k₀ and ``"loss"`` η of the humid
            (non-solid) contacts, ``"solid_stiffness"`` and ``"solid_loss"`` of the solid ones.
        """
        theta, w, s = (np.asarray(x, float) for x in (state.theta, state.wetted, state.solid))
        film_loss = self.damping_film * (theta / self.theta_ref) ** self.damping_exponent
        return {
            "solid_fraction": s,
            "stiffness": 1 + self.stiffening_film * self.surface_force(theta)
            + self.stiffening_bridge * w,
            "loss": self.damping_dry + film_loss,
            "solid_stiffness": np.full_like(s, self.solid_stiffness),
            "solid_loss": self.solid_damping + film_loss,
        }


@dataclass
class ContactState:
    """The contact state over time: film θ, wetted fraction w, solid fraction s (arrays)."""

    time: np.ndarray
    humidity: np.ndarray
    theta: np.ndarray
    wetted: np.ndarray
    solid: np.ndarray
    modes: np.ndarray = field(repr=False, default=None)

    def at(self, t):
        """The state interpolated (linearly) at time(s) `t` (s), clamped to the history."""
        t = np.asarray(t, float)
        if not np.all(np.isfinite(t)):
            raise ValueError("`t` must be finite.")
        if np.any(t < self.time[0]) or np.any(t > self.time[-1]):
            raise ValueError(f"`t` must lie in [{self.time[0]:g}, {self.time[-1]:g}] s.")
        get = lambda y: np.interp(t, self.time, y)  # noqa: E731
        return ContactState(t, get(self.humidity), get(self.theta), get(self.wetted),
                            get(self.solid))


def adsorbed_layers(humidity, c=10.0, k=0.75):
    """Water layers adsorbed at relative humidity H: the GAB isotherm.

    θ = c k H / ((1 − kH)(1 − kH + c k H)); k = 1 is BET. c ≈ 10, k ≈ 0.75 are typical of
    water on oxide surfaces (e.g. the native oxide of tungsten).
    """
    H = np.asarray(humidity, float)
    if not np.all(np.isfinite(H)) or np.any(H < 0) or np.any(H >= 1):
        raise ValueError("`humidity` must be a fraction in [0, 1).")
    x = k * H
    out = c * x / ((1 - x) * (1 - x + c * x))
    return float(out) if out.ndim == 0 else out


def condensation_gap(humidity, film_thickness, temperature_c=TEMPERATURE_C):
    """Widest slit that capillary condensation fills: g_c = r_m(H) + 2t (Eq. `Kelvin`).

    The meniscus across a slit is a cylinder of radius half the core width, whose Kelvin
    radius is r_m/2 (Eq. `Kelvin` is for a sphere): the core g − 2t fills when ≤ r_m. Zero
    humidity condenses nothing (g_c = 2t).
    """
    H = np.asarray(humidity, float)
    t = np.asarray(film_thickness, float)
    rm = np.where(H > _H_FLOOR, kelvin_radius(np.clip(H, _H_FLOOR, 1 - 1e-12),
                                              temperature_c), 0.0)
    out = rm + 2 * t
    return float(out) if out.ndim == 0 else out


def wetted_fraction(gap, mean, std):
    """P(g < `gap`) for gaps spread as a Gaussian (mean, std) truncated at g = 0."""
    g = np.asarray(gap, float)
    lo = special.ndtr(-mean / std)
    out = (special.ndtr((g - mean) / std) - lo) / (1 - lo)
    out = np.clip(out, 0.0, 1.0)
    return float(out) if out.ndim == 0 else out


def contact_history(law, time, humidity):
    """Integrate the contact state over a humidity history.

    Parameters
    ----------
    law : ContactLaw
    time : array_like
        Increasing times, s (the first is the start: the contacts are then in equilibrium
        with ``humidity[0]`` and have never been wetted, s = s₀).
    humidity : array_like
        H at those times (fraction), linear in between.

    Returns
    -------
    ContactState

    Notes
    -----
    Each step is exact for H constant over it (taken at the step's midpoint): every
    population relaxes as x → x_eq + (x − x_eq) e^(−Δt/τ); then the crushed fractions s_j are
    updated from the drying ŵ_j − w_j of each population (module docstring).
    The error is second order in the step (checked by halving it in the tests).
    """
    if not isinstance(law, ContactLaw):
        raise ValueError(f"`law` must be a ContactLaw, got {type(law).__name__}.")
    t = np.asarray(time, float)
    H = np.asarray(humidity, float)
    if t.ndim != 1 or t.size < 1 or H.shape != t.shape:
        raise ValueError("`time` and `humidity` must be 1-D arrays of the same length.")
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ValueError("`time` must be finite and strictly increasing.")
    if not np.all(np.isfinite(H)) or np.any(H < 0) or np.any(H >= 1):
        raise ValueError("`humidity` must be a fraction in [0, 1).")
    taus = law.mode_times
    n = t.size
    theta = np.empty(n)
    modes = np.empty((n, N_MODES))
    solid = np.empty(n)
    theta[0] = law.film(H[0])
    modes[0] = law.wetted_equilibrium(H[0])
    solid[0] = law.solid_initial
    dt = np.diff(t)
    h_mid = 0.5 * (H[1:] + H[:-1])
    th_eq = law.film(h_mid)
    w_eq = law.wetted_equilibrium(h_mid)
    decay_film = np.exp(-dt / law.tau_film)
    decay = np.exp(-dt[:, None] / taus[None, :])
    peak = modes[0].copy()                     # wettest state of each population so far
    crushed = np.full(N_MODES, law.solid_initial)
    for i in range(n - 1):
        theta[i + 1] = th_eq[i] + (theta[i] - th_eq[i]) * decay_film[i]
        modes[i + 1] = w_eq[i] + (modes[i] - w_eq[i]) * decay[i]
        np.maximum(peak, modes[i + 1], out=peak)
        dried = peak * (1 - modes[i + 1] / np.where(peak > 0, peak, 1.0)) ** CRUSH_EXPONENT
        np.maximum(crushed, 1 - (1 - law.solid_initial) * np.exp(-law.solid_gain * dried),
                   out=crushed)
        solid[i + 1] = crushed.mean()
    return ContactState(t, H, theta, modes.mean(axis=1), solid, modes)


#: The contact law used by the virtual rig (see `FITTED`).
PAPER_CONTACTS = ContactLaw()

#: Which parameters of `PAPER_CONTACTS` were fitted once to the paper's targets (the rest
#: follow from the sources named): parameter → the target it is set by. The stiffness and loss
#: parameters marked (fit) are the result of `benchmarks/fit_contact_law.py` (Nelder–Mead, 200
#: trials from a physical guess, on all of that script's targets at once; the values are its
#: output rounded to 3 digits); the others were set by hand on their own target.
FITTED = {
    "dry_sound_speed (simulators.media.HumidGranular)": "f_g ≈ 2.0 kHz in the first dry state",
    "stiffening_film": "(fit) f_g rising from ≈ 2.0 kHz (dry) at 43 %, still below f₀",
    "stiffening_exponent": "(fit) f_g below f₀ at 43 % and above it at 73 % (Fig. `glove_box`)",
    "stiffening_bridge": "(fit) the ≈ ln t rise of f_g at 90 % and f_g ≈ 2.2 kHz at its start",
    "damping_dry": "(fit) the width of f_g in the first dry state (and the bar's α there)",
    "damping_film": "(fit) the width growing with humidity; the bar-like α flat over 43–73 % "
                    "and several times higher at 90 %",
    "damping_exponent": "(fit) very broad at 90 % (Q_g ≈ 1.1: a single bar mode, beyond the "
                        "exceptional point) while narrow at 43 %",
    "screening": "f_g dropping at 90 % (≈ 2.2 kHz in the paper)",
    "solid_initial": "the weak ≈ 4.5 kHz resonance at 43 % and 73 %",
    "solid_gain": "the single sharp f_g ≈ 4.3 kHz after the desiccant",
    "solid_stiffness": "f_g ≈ 4.3 kHz after the desiccant",
    "solid_damping": "(fit) its sharpness, Q_g 2.5 × the first dry one (and the bar's small "
                     "final damping)",
    "tau_min": "the speed of the log-time rise at 90 %",
}
#: The parameters that follow from a source rather than a fit.
FOLLOWS = {
    "temperature_c": "the paper's 26.5 °C (§`sec:granmdehum`)",
    "gab_c, gab_k": "typical GAB constants of water on oxides (c ≈ 10, k ≈ 0.75)",
    "monolayer": "one layer of water, 0.28 nm",
    "gap_mean, gap_std": "the AFM asperities of 10–20 nm (Fig. `surface_roughness`)",
    "tau_max": "about the campaign's length, 100 h (the filling goes on through a stage)",
    "tau_film": "minutes: adsorption of a few layers",
    "theta_ref": "two structured water layers",
}
