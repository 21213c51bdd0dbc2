"""The paper's numbers, once (SI units): the cavity, the grains, the flex bar, the empty bar.

Every module that needs one of these imports it from here (simulators, the application, the
benchmarks); nothing retypes them. Sources are the paper's sections (§`sec:expproc`,
§`sec:resbar`, §`sec:timo`, §`sec:samphand`) and DESIGN.md's table.
"""

import math

__all__ = [
    "CAVITY_RADIUS", "CAVITY_DEPTH", "CAVITY", "TUNGSTEN_DENSITY", "TUNGSTEN_GRAIN_MASS",
    "TUNGSTEN_GRAIN_MASS_SPREAD", "BAR", "BAR_F0_HZ", "BAR_Q0", "TIMOSHENKO_K",
    "BAR_NO_CAVITY", "MISSING_MASS", "TEMPERATURE_C", "DRY_F_G_HZ",
]

#: The cup's (and the bar's) cavity, §`sec:expproc`: diameter 2.54 cm, height 3.07 cm.
CAVITY_RADIUS = 0.0254 / 2
CAVITY_DEPTH = 0.0307
#: The cavity as keyword arguments of :class:`analysis.beams.CavityBar`.
CAVITY = {"cavity_radius": CAVITY_RADIUS, "cavity_depth": CAVITY_DEPTH}

#: Tungsten granules (§`sec:expproc`): density (kg/m³), mean grain mass 44.2 ± 18.0 µg.
TUNGSTEN_DENSITY = 19300.0
TUNGSTEN_GRAIN_MASS = 44.2e-9
TUNGSTEN_GRAIN_MASS_SPREAD = 18.0e-9

#: The flex bar (§`sec:resbar`): stainless steel 20.32 × 3.81 × 3.18 cm, flexing across its
#: 3.18 cm thickness, ρ = 7830 kg/m³, V_c = 5800 m/s, V_s = 3100 m/s (keyword arguments of
#: :class:`analysis.beams.Bar`, without the loss factor).
BAR = {"length": 0.2032, "width": 0.0381, "thickness": 0.0318, "density": 7830.0,
       "vc": 5800.0, "vs": 3100.0}
#: Timoshenko shear coefficient of the rectangular section (§`sec:timo`).
TIMOSHENKO_K = 8.0 / 9.0
#: The empty bar's measured fundamental (Hz, ± 0.1 %) and quality factor (§`sec:resbar`).
BAR_F0_HZ = 3014.0
BAR_Q0 = 1004.0
#: Table I's bar without a cavity: 20.32 × 3.05 × 3.81 cm (full theory 3529 / 4260 Hz).
BAR_NO_CAVITY = dict(BAR, width=0.0305, thickness=0.0381)
#: The steel missing from the bar's cavity, M_h = ρ π a² L (Eq. `density2`), kg.
MISSING_MASS = BAR["density"] * math.pi * CAVITY_RADIUS**2 * CAVITY_DEPTH

#: Temperature of the glove-box campaign (§`sec:granmdehum`), °C.
TEMPERATURE_C = 26.5
#: f_g, the main resonance of M̃, of the compacted tungsten in the campaign's first dry state
#: (§`sec:granmdehum`, Fig. `Mvstime`): ≈ 2.0 kHz. The media's dry stiffness is fitted to it.
DRY_F_G_HZ = 2000.0
