"""Equilibrium relative humidity over saturated salt solutions (the glove box's humidity source).

Greenspan, "Humidity fixed points of binary saturated aqueous solutions", J. Res. Natl. Bur.
Stand. 81A, 89–96 (1977), Table 1: RH(t) = A₀ + A₁t + A₂t² + A₃t³ (%RH, t in °C), each
salt's polynomial fitted to the collected measurements over its range. The paper
(§`sec:granmdehum`) names the humidities (43 %, ≈ 70–73 %, 90 %, desiccant) but not its
salts; `PAPER_SALTS` says which salts this project uses for them and why.

Coefficients from Greenspan's Table 1 as transcribed in public code, with two signs corrected
against his Table 2 (the transcriptions give A₁ < 0 for both): LiCl's A₁ is positive (Table
2: 11.23 % at 0 °C, 11.30 % at 25 °C, 11.10 % at 50 °C) and so is K₂CO₃'s (43.13 % at 0 °C
rising to 43.17 % at 30 °C).
The tests check every polynomial against Greenspan's tabulated values (Table 2) at 0, 25
and 50 °C.
"""

from __future__ import annotations

import numpy as np

from analysis.paper import TEMPERATURE_C

__all__ = ["GREENSPAN", "saturated_salt_humidity", "SALTS", "PAPER_SALTS", "PAPER_SCHEDULE_H",
           "PAPER_DURATION_H",
           "DESICCANT_HUMIDITY"]

#: Salt → (A₀, A₁, A₂, A₃, t_min °C, t_max °C), RH in % (Greenspan 1977, Table 1).
GREENSPAN = {
    "LiCl": (11.2323, 0.00824245, -0.214890e-3, 0.0, 0.0, 100.0),
    "MgCl2": (33.6686, -0.00797397, -0.108988e-2, 0.0, 0.0, 100.0),
    "K2CO3": (43.1315, 0.00147523, 0.0, 0.0, 0.0, 30.0),
    "NaCl": (75.5164, 0.0398321, -0.265459e-2, 0.284800e-4, 0.0, 80.0),
    "KCl": (88.6190, -0.193340, 0.899706e-3, 0.0, 0.0, 90.0),
    "KNO3": (96.3361, 0.0112371, -0.484514e-2, 0.0, 0.0, 50.0),
    "K2SO4": (98.7792, -0.0590502, 0.0, 0.0, 0.0, 50.0),
}
#: Names accepted by :func:`saturated_salt_humidity`.
SALTS = tuple(GREENSPAN)

#: Equilibrium RH (fraction) over a fresh desiccant (anhydrous CaSO₄ / silica gel: below
#: 1 %; the box itself never gets there, its leak to the room sets the floor).
DESICCANT_HUMIDITY = 0.005

#: The salts standing for the paper's humidities (§`sec:granmdehum`, T = 26.5 °C): the
#: paper's readings are the box's, ≈ 6 % of the way from the salt's equilibrium to the
#: room's humidity (a glove box exchanges vapour with the room through its gloves and
#: seals; see ``simulators.glovebox``): K₂CO₃ 43.2 % → 43 %, NaCl 75.2 % → 73 %,
#: KNO₃ 93.2 % → 90 %.
PAPER_SALTS = {"43%": "K2CO3", "73%": "NaCl", "90%": "KNO3"}


def saturated_salt_humidity(salt, temperature_c=TEMPERATURE_C):
    """Equilibrium relative humidity over a saturated solution of `salt` (a fraction).

    Parameters
    ----------
    salt : str
        One of :data:`SALTS` (``"K2CO3"``, ``"NaCl"``, ...) or ``"desiccant"``.
    temperature_c : float or array_like
        Temperature, °C, inside the salt's range of validity.

    Returns
    -------
    float or ndarray
        H in (0, 1).

    References
    ----------
    L. Greenspan, J. Res. Natl. Bur. Stand. 81A, 89 (1977), Table 1.

    Examples
    --------
    >>> round(saturated_salt_humidity("NaCl", 25.0) * 100, 2)
    75.3
    """
    t = np.asarray(temperature_c, dtype=float)
    if t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError("`temperature_c` must be finite.")
    if salt == "desiccant":
        out = np.full(t.shape, DESICCANT_HUMIDITY)
        return float(out) if out.ndim == 0 else out
    if salt not in GREENSPAN:
        raise ValueError(f"`salt` must be one of {SALTS} or 'desiccant', got {salt!r}.")
    a0, a1, a2, a3, lo, hi = GREENSPAN[salt]
    if np.any(t < lo) or np.any(t > hi):
        raise ValueError(f"`temperature_c` must lie in [{lo:g}, {hi:g}] °C for {salt} "
                         f"(Greenspan's range), got {temperature_c!r}.")
    rh = (a0 + t * (a1 + t * (a2 + t * a3))) / 100.0
    return float(rh) if rh.ndim == 0 else rh

#: The paper's sequence (§`sec:granmdehum`, Figs. `glove_box`, `decay_rate`): dry
#: (desiccant) at the start, 43 %, ≈ 73 %, 90 % from t = 80 h, desiccant again, about
#: 120 h in all: (start hour, source). The paper gives the 80 h step and the total; the other
#: switch times are read off its narrative (43–70 % "in the first 80 hours", the exceptions
#: "from 80 to 110 hours").
PAPER_SCHEDULE_H = ((0.0, "desiccant"), (6.0, "K2CO3"), (40.0, "NaCl"), (80.0, "KNO3"),
                    (105.0, "desiccant"))
#: Length of the paper's campaign, h.
PAPER_DURATION_H = 125.0
