"""What the cup (and the bar's cavity) hold: media of several fidelities behind one interface.

A medium has ``.name``, ``.static_mass`` (kg), ``.effective_mass(omega)`` — the contents'
dynamic effective mass M̃(ω) = M₁ + iM₂ (paper Eq. `def`, cup excluded) for real or complex
angular frequency, scalar or array — and optionally ``.split(omega)`` → {"bottom", "side",
"total"}. The physics is in :mod:`analysis.models`; these classes only choose parameters and
cache results.

All media default to the paper's cavity: diameter 2.54 cm, depth 3.07 cm (§`sec:expproc`).
"""

from collections import OrderedDict

import numpy as np

from analysis.models import (
    GRANULAR_DEFAULTS,
    PACKING_FRACTION,
    PAPER_CUP_HEIGHT,
    PAPER_CUP_RADIUS,
    TUNGSTEN_DENSITY,
    humid_granular_column,
)

__all__ = [
    "CAVITY_RADIUS", "CAVITY_DEPTH", "TUNGSTEN_DENSITY",
    "Medium", "EmptyMedium", "LiquidMedium", "ViscousMedium", "GranularContinuum",
    "HumidGranular",
]

#: The paper's cavity (cup and bar): diameter 2.54 cm, height 3.07 cm.
CAVITY_RADIUS = PAPER_CUP_RADIUS
CAVITY_DEPTH = PAPER_CUP_HEIGHT

_CACHE_SIZE = 8192


def _positive(name, value):
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"`{name}` must be a finite number > 0, got {value!r}.")
    return value


class Medium:
    """Base class: caches M̃ at scalar frequencies; subclasses implement `_effective_mass`."""

    name = "medium"
    static_mass = 0.0

    def __init__(self):
        self._cache = OrderedDict()

    def _effective_mass(self, omega):  # pragma: no cover - abstract
        raise NotImplementedError

    def effective_mass(self, omega):
        """M̃(ω) in kg (contents only) at real or complex angular frequency `omega` (rad/s)."""
        if np.ndim(omega) == 0:
            key = complex(omega)
            if not np.isfinite(key):
                raise ValueError(f"`omega` must be finite, got {omega!r}.")
            hit = self._cache.get(key)
            if hit is None:
                hit = complex(np.asarray(self._effective_mass(np.asarray([key])))[0])
                self._cache[key] = hit
                if len(self._cache) > _CACHE_SIZE:
                    self._cache.popitem(last=False)
            return hit
        w = np.asarray(omega)
        if not np.all(np.isfinite(w)):
            raise ValueError("`omega` must be finite.")
        return np.asarray(self._effective_mass(w.astype(complex).ravel())).reshape(w.shape)

    def __repr__(self):
        return f"<{type(self).__name__} {self.name!r} static_mass={self.static_mass:.6g} kg>"


class EmptyMedium(Medium):
    """Nothing in the cup: M̃ ≡ 0."""

    name = "empty"
    static_mass = 0.0

    def _effective_mass(self, omega):
        return np.zeros(np.shape(omega), complex)

    def split(self, omega):
        """Bottom/side/total split (all zero)."""
        z = self.effective_mass(omega)
        return {"bottom": z, "side": z, "total": z}


class LiquidMedium(Medium):
    """A liquid filling the cavity to `fill_height`: Model I, Eq. `fluid1`.

    Parameters
    ----------
    liquid : str
        A name known to ``analysis.liquids.get_liquid`` ("fluorocarbon" (default, the liquid
        of Fig. `fluorinert`), "water", "ethanol", "glycerol"); density and sound speed come
        from that table.
    fill_height : float, optional
        Height of the liquid column L (m). Default: ``analysis.liquids.FLUOROCARBON_FILL``
        (28.6 mm, λ/4 at 6 kHz as in Fig. `fluorinert`) for the fluorocarbon, the full cavity
        depth (30.7 mm) for the others.
    radius : float
        Cavity radius a (m).
    tau : float
        Loss time τ of Model I's bulk modulus K₀(1 − iωτ) (s). Default 1 µs: an effective
        loss standing in for the wall boundary layer and the cup's own compliance, giving the
        λ/4 resonance a width (Q ≈ 1/ωτ ≈ 25 at 6 kHz) like the one visible in Fig.
        `fluorinert`; the liquids' bulk viscosity alone would give Q ~ 10⁵.
    """

    def __init__(self, liquid="fluorocarbon", fill_height=None, radius=CAVITY_RADIUS,
                 tau=1e-6):
        super().__init__()
        from analysis.liquids import FLUOROCARBON_FILL, get_liquid

        try:
            props = get_liquid(liquid)
        except ValueError as exc:
            raise ValueError(f"`liquid`: {exc}") from None
        self.liquid = props
        self.name = props.name
        self.density = float(props.density)
        self.sound_speed = float(props.sound_speed)
        if fill_height is None:
            fill_height = FLUOROCARBON_FILL if props.name == "fluorocarbon" else CAVITY_DEPTH
        self.fill_height = _positive("fill_height", fill_height)
        self.radius = _positive("radius", radius)
        self.tau = float(tau)
        if not (np.isfinite(self.tau) and self.tau >= 0):
            raise ValueError(f"`tau` must be >= 0, got {tau!r}.")
        self._params = props.model_one_params(self.fill_height, self.radius, self.tau)
        self.bulk_modulus = self._params["bulk_modulus"]
        self.static_mass = self._params["static_mass"]

    @property
    def quarter_wave_hz(self):
        """f at which the fill is λ/4 for the lossless liquid (Hz): L(f)·f = V/4 is constant."""
        from analysis.liquids import quarter_wave_height

        return quarter_wave_height(self.liquid, 1.0) / self.fill_height

    def _effective_mass(self, omega):
        from analysis.models import model_one

        return model_one(omega, **self._params)

    def split(self, omega):
        """All of Model I's M̃ is borne by the bottom (§`sec:contmod`)."""
        m = self.effective_mass(omega)
        return {"bottom": m, "side": 0 * m, "total": m}


class ViscousMedium(Medium):
    """A very viscous, infinitely compressible fluid: Model II, Eq. `fluid2`.

    Parameters
    ----------
    viscosity : float
        η (Pa·s); default 5 × 10³ Pa·s = 5 × 10⁴ Poise, inside the paper's η_eff range
        [3–10] × 10⁴ Poise (§`sec:granmed`).
    density : float
        ρ (kg/m³); default tungsten granules at packing fraction 0.6.
    fill_height, radius : float
        L and a (m); default the paper's cavity.
    """

    name = "viscous"

    def __init__(self, viscosity=5.0e3, density=PACKING_FRACTION * TUNGSTEN_DENSITY,
                 fill_height=CAVITY_DEPTH, radius=CAVITY_RADIUS):
        super().__init__()
        self.viscosity = _positive("viscosity", viscosity)
        self.density = _positive("density", density)
        self.fill_height = _positive("fill_height", fill_height)
        self.radius = _positive("radius", radius)
        self.static_mass = self.density * np.pi * self.radius**2 * self.fill_height

    def _effective_mass(self, omega):
        from analysis.models import model_two

        return model_two(omega, self.static_mass, self.radius, self.density, self.viscosity)

    def split(self, omega):
        """Model II's M̃ is borne by the side wall (§`sec:contmod`)."""
        m = self.effective_mass(omega)
        return {"bottom": 0 * m, "side": m, "total": m}


class GranularContinuum(Medium):
    """The continuum granular stand-in: ``analysis.models.granular_column``.

    A 1-D column of tungsten granules in the paper's cup, modulus ∝ depth^(1/3) (Hertz
    contacts under the column's weight, cf. the stiffness estimates Eqs. `Hertz1`, `Hertz2`),
    lossy, with side-wall shear drag, solved at each complex ω; M̃ as in Eq. `def`.

    Parameters
    ----------
    preset : {"compacted", "tapped"}
        Starting parameters, as the paper's two filling protocols (Fig. `F_a_m`):

        - ``"compacted"`` (default; press and plunger, the protocol of the humidity study):
          V = 450 m/s, tanδ = 0.13, η_w = 50 Pa·s → f_g ≈ 3.56 kHz, Q_g ≈ 5.7; in the bar,
          a main mode ≈ 2587 Hz with Q ≈ 46 and a grain-like mode ≈ 4.13 kHz, like the
          paper's loaded-bar example (2600 Hz, Q 46, §`sec:resbar`);
        - ``"tapped"``: ``analysis.models.GRANULAR_DEFAULTS`` (V = 340 m/s → f_g ≈ 2.5 kHz,
          Q_g ≈ 3, M₂ ≈ ω^(−1/2) above ≈ 10 kHz as in Fig. `viscosity`).
    **params
        Keywords of ``granular_column`` (static_mass, height, radius, sound_speed,
        loss_tangent, wall_drag, exponent, loss_model, n_nodes) overriding the preset. The cup
        is the paper's, M₀ ≈ 0.180 kg (packing fraction 0.6).
    """

    PRESETS = {
        "compacted": {"sound_speed": 450.0, "loss_tangent": 0.13, "wall_drag": 50.0},
        "tapped": {},
    }

    def __init__(self, preset="compacted", **params):
        super().__init__()
        from analysis.models import GRANULAR_DEFAULTS, granular_column

        if preset not in self.PRESETS:
            raise ValueError(f"`preset` must be one of {sorted(self.PRESETS)}, got {preset!r}.")
        bad = {"split", "omega", "method"} & set(params)
        if bad:
            raise ValueError(f"GranularContinuum does not take {sorted(bad)}.")
        self.preset = preset
        self.params = {**self.PRESETS[preset], **params}
        granular_column(np.asarray([1.0]), **self.params)  # validates the parameters now
        self.static_mass = float(self.params.get("static_mass",
                                                 GRANULAR_DEFAULTS["static_mass"]))

    def _effective_mass(self, omega):
        from analysis.models import granular_column

        return granular_column(omega, **self.params)

    def split(self, omega):
        """{"bottom", "side", "total"} parts of M̃ (the acoustic Janssen effect)."""
        from analysis.models import granular_column

        w = np.asarray(omega)
        parts = granular_column(np.atleast_1d(w).astype(complex), split=True, **self.params)
        return {k: (v.reshape(w.shape) if w.ndim else complex(v[0])) for k, v in parts.items()}


class HumidGranular(Medium):
    """Tungsten grains whose contacts are in one humidity-mediated state (`analysis.humidity`).

    ``analysis.models.humid_granular_column`` with the contact properties `contacts`
    (:meth:`analysis.humidity.ContactLaw.properties` at one time) in the paper's cup; the
    glove box (:mod:`simulators.glovebox`) makes a new one as the contacts evolve.

    Parameters
    ----------
    contacts : dict
        Contact properties (scalars): solid fraction, stiffness and loss of both populations.
    dry_sound_speed : float
        V₀ of the first dry, compacted packing, m/s (fitted: f_g ≈ 2.0 kHz, §`sec:granmdehum`).
    wall_drag : float
        η_w of the side-wall boundary layer (the ``"compacted"`` preset's 50 Pa·s).
    """

    name = "granular-humid"
    #: V₀ (m/s): the first dry state's main resonance at ≈ 2.0 kHz (Fig. `Mvstime`).
    DRY_SOUND_SPEED = 254.0

    def __init__(self, contacts, *, dry_sound_speed=DRY_SOUND_SPEED, wall_drag=50.0, **params):
        super().__init__()
        self.contacts = {k: float(np.asarray(v)) for k, v in contacts.items()}
        self.params = {"dry_sound_speed": _positive("dry_sound_speed", dry_sound_speed),
                       "wall_drag": float(wall_drag), **params}
        humid_granular_column(np.asarray([1.0]), self.contacts, **self.params)  # validates
        self.static_mass = float(params.get("static_mass", GRANULAR_DEFAULTS["static_mass"]))

    def _effective_mass(self, omega):
        return humid_granular_column(omega, self.contacts, **self.params)
