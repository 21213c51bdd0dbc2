"""Calibrate the stiffness and loss parameters of `analysis.humidity.PAPER_CONTACTS` once, on
the paper's glove-box targets (§`sec:granmdehum`): the reproducible fit behind `FITTED`.

The contact *state* (film θ, wetted fraction w, solid fraction s) over the paper schedule does
not depend on the fitted parameters, so it is integrated once per cavity; each trial law then
only maps the state to stiffness and loss (`ContactLaw.properties`), finds the grains' main
resonance (pole of the cup's M̃, `granular_column_poles`) and the exact bar-like mode of the
bar (`loaded_bar.exact_modes` with the bar cavity's `HumidGranular`). The objective is the sum
of squared log-deviations from the paper's targets (numbers where the paper gives one, one-sided
with a stated margin where it gives an order or a comparison):

- f_g ≈ 2 200 Hz when the cup first sits at 90 % (88 h); f_g rising at 43 % (> 1.05 × dry) but
  below f₀ (× 0.95: the bar-like mode above f₀), above f₀ at 73 % (× 1.04: the bar-like mode
  below; these orderings weigh `ORDER` times more);
  at 90 % rising ≈ ln t (equal rise per ln(t − 80 h) over 88–95 h and 95–104 h);
- the width f_g/Q_g rising with humidity (× 1.1 at 43 % and again at 73 %), very broad at
  90 % (× 1.5 the 73 % one at 88 h), and Q_g(90 %, 104 h) ≤ 1.2 (the paper finds a single bar resonance there: beyond
  the exceptional point of the bar–grain pair);
- after drying f_g "extremely sharp": Q_g(124 h) ≥ 2.5 Q_g(3 h);
- the bar-like α "varies little" over 43–73 % (max/min over the stage's epochs ≤ 1.3), "rises
  enormously" at 90 % (≥ 3.5 × the 43–73 % median at every epoch from 88 h, the bar cavity
  above 85 %), and after drying "much smaller" than in the first dry state (≤ 0.4 ×).

Why the guess looks as it does: the bar-like mode borrows the grains' damping γ = ω_g/Q_g in
proportion to its grain content; for an underdamped pair (43–73 %) α grows with γ, while past
the exceptional point (γ ω₀ ≳ |ω_g² − ω₀²|, one bar mode left, as the paper finds at 90 %) α
falls as 1/γ and as f_g creeps toward f₀ by log-time stiffening. So the 43–73 % α is kept low
and flat by a film loss that stays small until the film is thicker than the structured layers
(a steep η(θ)), and the 90 % α stays high over the whole stage only if the log-time rise of
f_g is modest (a small `stiffening_bridge`) and Q_g ≈ 1.1, just past the exceptional point.

The first dry f_g ≈ 2.0 kHz (`HumidGranular.DRY_SOUND_SPEED`), the final f_g ≈ 4.3 kHz
(`solid_stiffness`), the weak 4.5 kHz resonance (`solid_initial`) and the crushing
(`solid_gain`) are set by their own targets and kept; so are the screening δθ and τ_min
(whose targets — the drop at 90 % and the log-time rise — the fitted ones also meet).

    OPENBLAS_NUM_THREADS=1 python benchmarks/fit_contact_law.py [--start current] [--maxfev 200]

prints the start and fitted parameters, each target against its value, the objective and the
CPU time (200 trials of ≈ 4 s CPU). Its run for `PAPER_CONTACTS` (objective 0.05 → 0.0020):
every target met but f_g(73 %) at 1.028 f₀ (asked 1.04), α(90 %) ≥ 3.47 × the median (asked
3.5), the 43–73 % α within 1.33 (asked 1.3) and Q_g(final) 2.47 × Q_g(dry) (asked 2.5) — the
targets pull against each other at the per-cent level.
"""

import argparse
import time
from dataclasses import replace

import numpy as np
from scipy import optimize

from analysis import loaded_bar
from analysis.humidity import PAPER_CONTACTS
from analysis.models import granular_column_poles
from analysis.paper import BAR_F0_HZ
from simulators.bar import paper_cavity_bar
from simulators.glovebox import HOUR, GloveBoxScene
from simulators.media import HumidGranular

#: The fitted parameters, in the order of the search vector (searched in log).
NAMES = ("damping_dry", "damping_film", "damping_exponent", "stiffening_film",
         "stiffening_exponent", "stiffening_bridge", "solid_damping")
#: The start of the search: a physical guess (module docstring of `analysis.humidity`):
#: η(θ) steep enough that the film only damps beyond the structured layers, the surface
#: force ∝ θ^m rising from 43 % to 73 % by the ratio f_g(73 %)/f_g(43 %) asks.
START = {"damping_dry": 0.065, "damping_film": 0.11, "damping_exponent": 4.9,
         "stiffening_film": 0.07, "stiffening_exponent": 4.5, "stiffening_bridge": 2.0,
         "solid_damping": 0.005}
#: Epochs (h) of the paper schedule: first dry, 43–73 % stage, 90 % stage, after drying.
DRY, STAGE, HUMID, FINAL = 3.0, (16.0, 39.0, 51.0, 79.0), (88.0, 96.0, 104.0), 124.0
#: Target values and margins (module docstring).
F_G_90 = 2200.0
#: Weight of the orderings against f₀ (which side of f₀ the bar-like mode lies on is what
#: the paper's Fig. `glove_box` shows; the other targets are magnitudes).
ORDER = 3.0


class Campaign:
    """The paper schedule's contact states, integrated once, and the bar."""

    def __init__(self):
        self.scene = GloveBoxScene(law=PAPER_CONTACTS)
        self.bar = paper_cavity_bar()
        self.band = loaded_bar.default_band(BAR_F0_HZ)
        hours = sorted({DRY, *STAGE, *HUMID, 95.0, FINAL})
        self.states = {c: {h: self.scene.history[c].at(h * HOUR) for h in hours}
                       for c in ("cup", "bar")}

    def grains(self, law, cavity, hour):
        """(f_g, Q_g) of the main resonance: the pole of the heavier contact network."""
        c = law.properties(self.states[cavity][hour])
        v0 = HumidGranular.DRY_SOUND_SPEED
        s = float(c["solid_fraction"])
        k, eta = (("solid_stiffness", "solid_loss") if s > 0.5 else ("stiffness", "loss"))
        p = granular_column_poles(1, sound_speed=v0 * np.sqrt(float(c[k])),
                                  loss_tangent=float(c[eta]), wall_drag=50.0)[0]
        return p.real / (2 * np.pi), p.real / (2 * abs(p.imag))

    def bar_alpha(self, law, hour):
        """α (1/s) of the exact bar-like mode of the bar at `hour`."""
        medium = HumidGranular(law.properties(self.states["bar"][hour]))
        modes = loaded_bar.exact_modes(self.bar, medium.effective_mass, self.band, n_seeds=12)
        return next(m for m in modes if m.kind == "bar-like").alpha

    def observe(self, law):
        fg = {h: self.grains(law, "cup", h) for h in self.states["cup"]}
        alpha = {h: self.bar_alpha(law, h) for h in (DRY, *STAGE, *HUMID, FINAL)}
        return fg, alpha


def residuals(fg, alpha):
    """Named log-residuals (0 when a target is met; one-sided targets count only misses)."""
    below = lambda x, limit: min(0.0, np.log(limit / x))  # noqa: E731 — x ≤ limit
    above = lambda x, limit: min(0.0, np.log(x / limit))  # noqa: E731 — x ≥ limit
    f, q = {h: v[0] for h, v in fg.items()}, {h: v[1] for h, v in fg.items()}
    w = {h: f[h] / q[h] for h in f}                       # full width at half power
    median = float(np.median([alpha[h] for h in STAGE]))
    ln = np.log(np.array([88.0, 95.0, 104.0]) - 80.0)
    slopes = np.diff([f[88.0], f[95.0], f[104.0]]) / np.diff(ln)
    return {
        "f_g(88 h) = 2200 Hz": np.log(f[88.0] / F_G_90),
        "f_g(43 %) > 1.05 f_g(dry)": ORDER * above(f[39.0], 1.05 * f[DRY]),
        "f_g(43 %) < 0.95 f0": ORDER * below(f[39.0], 0.95 * BAR_F0_HZ),
        "f_g(73 %) > 1.04 f0": ORDER * above(f[79.0], 1.04 * BAR_F0_HZ),
        "f_g(104 h) > 1.03 f_g(88 h)": above(f[104.0], 1.03 * f[88.0]),
        "ln-t slope ratio = 1": np.log(max(slopes[1], 1e-3) / max(slopes[0], 1e-3)),
        "width(43 %) > 1.1 width(dry)": above(w[39.0], 1.1 * w[DRY]),
        "width(73 %) > 1.1 width(43 %)": above(w[79.0], 1.1 * w[39.0]),
        "width(88 h) > 1.5 width(73 %)": above(w[88.0], 1.5 * w[79.0]),
        "Q_g(104 h) < 1.2": below(q[104.0], 1.2),
        "Q_g(final) > 2.5 Q_g(dry)": above(q[FINAL], 2.5 * q[DRY]),
        "α 43-73 %: max/min < 1.3": below(max(alpha[h] for h in STAGE)
                                         / min(alpha[h] for h in STAGE), 1.3),
        "α 90 % > 3.5 median": above(min(alpha[h] for h in HUMID), 3.5 * median),
        "α final < 0.4 α dry": below(alpha[FINAL], 0.4 * alpha[DRY]),
    }


def report(law, camp, title):
    fg, alpha = camp.observe(law)
    res = residuals(fg, alpha)
    median = float(np.median([alpha[h] for h in STAGE]))
    print(f"--- {title}: " + ", ".join(f"{n}={getattr(law, n):.4g}" for n in NAMES))
    print("  hour  f_g (Hz)  Q_g   bar-like α (1/s)  α/median")
    for h in sorted(fg):
        a = alpha.get(h, float("nan"))
        print(f"  {h:5.0f} {fg[h][0]:8.0f} {fg[h][1]:5.2f} {a:12.0f} {a / median:9.2f}")
    for name, r in res.items():
        print(f"  {'met ' if abs(r) < 1e-9 else 'MISS'} {name:30s} log-residual {r:+.3f}")
    print(f"  objective {sum(r * r for r in res.values()):.4g}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--start", choices=("guess", "current"), default="guess",
                        help="start from START (default) or from PAPER_CONTACTS")
    parser.add_argument("--maxfev", type=int, default=120)
    args = parser.parse_args()
    c0, w0 = time.process_time(), time.time()
    camp = Campaign()
    start = START if args.start == "guess" else {n: getattr(PAPER_CONTACTS, n) for n in NAMES}
    law0 = replace(PAPER_CONTACTS, **start)
    report(law0, camp, "start")
    n_eval, best = [0], [np.inf]

    def objective(x):
        n_eval[0] += 1
        law = replace(PAPER_CONTACTS, **dict(zip(NAMES, np.exp(x), strict=True)))
        value = float(sum(r * r for r in residuals(*camp.observe(law)).values()))
        best[0] = min(best[0], value)
        if n_eval[0] % 10 == 0:
            print(f"  trial {n_eval[0]:4d}: best objective {best[0]:.4g} "
                  f"({time.process_time() - c0:.0f} s CPU)", flush=True)
        return value

    x0 = np.log([start[n] for n in NAMES])
    fit = optimize.minimize(objective, x0, method="Nelder-Mead",
                            options={"maxfev": args.maxfev, "xatol": 1e-3, "fatol": 1e-6,
                                     "initial_simplex": x0 + np.vstack(
                                         [np.zeros(len(x0)), 0.1 * np.eye(len(x0))])})
    law = replace(PAPER_CONTACTS, **dict(zip(NAMES, np.exp(fit.x), strict=True)))
    report(law, camp, f"fitted ({n_eval[0]} trials, {fit.message})")
    print(f"CPU {time.process_time() - c0:.0f} s, wall {time.time() - w0:.0f} s")


if __name__ == "__main__":
    main()
