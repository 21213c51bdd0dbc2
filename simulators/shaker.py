"""The effective-mass apparatus: shaker (amplifier, armature, suspension), force gauge and cup.

Frequency-domain transfer functions per volt of generator channel 1, evaluated at the drive
frequency, with time dependence e^(−iωt) (so d/dt → −iω, a passive loss is k(1 − iη)).

Mechanics (two axial degrees of freedom plus the cup's rocking)::

    F_d = K_f · H_amp(ω) · V                      amplifier + voice coil (N per V of drive)
    −ω² m_a X_a = F_d − (k_s − iω c_s) X_a − k_g* (X_a − X_c)   armature on its suspension
    −ω² (M_c + M̃(ω)) X_c = k_g* (X_a − X_c)      cup + contents on the force gauge
    F = k_g* (X_a − X_c) = (M_c + M̃) a,   a = −ω² X_c             (paper Eq. `def`)

The force gauge reads the force transmitted to the cup, so F/a = M_c + M̃ holds exactly, at
every frequency, whatever the shaker does. The cup also rocks (the "wobble" of §`sec:expproc`):
the axial force acts with a small eccentricity e, driving a rocking mode of the cup on the gauge,

    J (ω_w² − iω ω_w/Q_w − ω²) Θ = e F,

and accelerometers A and B, at ±r from the axis, read a ± a_w with a_w = −ω² r Θ. Their mean is
exactly the axial acceleration.
"""

from dataclasses import dataclass, field

import numpy as np

from analysis import paper

__all__ = ["Cup", "Shaker", "CupRig", "ALUMINIUM_DENSITY"]

ALUMINIUM_DENSITY = 2700.0


def _check_positive(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"`{name}` must be a finite number > 0, got {value!r}.")


@dataclass(frozen=True)
class Cup:
    """A rigid aluminium cup with the paper's cavity, two accelerometers and a wobble mode.

    Default geometry: a solid Al cylinder Ø 45 mm × 42 mm high with the cavity (Ø 25.4 mm,
    30.7 mm deep) bored in its top, plus 12 g of attached hardware (two 4.5 g accelerometers and
    the 3 g top of the force gauge above its sensing element): M_c ≈ 0.147 kg.

    Parameters
    ----------
    outer_radius, height : float
        Cup body (m).
    cavity_radius, cavity_depth : float
        The cavity (m); the paper's Ø 2.54 cm × 3.07 cm.
    density : float
        Cup material (kg/m³); aluminium.
    hardware_mass : float
        Mass moving with the cup besides its body (kg).
    wobble_hz, wobble_q : float
        Rocking mode of the cup on the gauge (paper: near 6 kHz).
    eccentricity : float
        Offset of the axial force's line of action from the cup's axis (m).
    accel_offset : float
        Distance of accelerometers A (+) and B (−) from the axis (m).
    """

    outer_radius: float = 0.0225
    height: float = 0.042
    cavity_radius: float = paper.CAVITY_RADIUS
    cavity_depth: float = paper.CAVITY_DEPTH
    density: float = ALUMINIUM_DENSITY
    hardware_mass: float = 0.012
    wobble_hz: float = 6000.0
    wobble_q: float = 25.0
    eccentricity: float = 4e-4
    accel_offset: float = 0.015

    def __post_init__(self):
        _check_positive(self, "outer_radius", "height", "cavity_radius", "cavity_depth",
                        "density", "wobble_hz", "wobble_q", "eccentricity", "accel_offset")
        if not (np.isfinite(self.hardware_mass) and self.hardware_mass >= 0):
            raise ValueError(f"`hardware_mass` must be >= 0, got {self.hardware_mass!r}.")
        if self.cavity_radius >= self.outer_radius or self.cavity_depth >= self.height:
            raise ValueError("`cavity_radius`/`cavity_depth` must fit inside the cup body.")

    @property
    def body_mass(self):
        """Mass of the aluminium body (kg)."""
        solid = np.pi * self.outer_radius**2 * self.height
        hole = np.pi * self.cavity_radius**2 * self.cavity_depth
        return self.density * (solid - hole)

    @property
    def mass(self):
        """M_c: everything that moves rigidly with the cup above the gauge (kg)."""
        return self.body_mass + self.hardware_mass

    @property
    def rocking_inertia(self):
        """Moment of inertia about a diameter of the base (kg m²), the rocking axis."""
        R, h, a, d, rho = (self.outer_radius, self.height, self.cavity_radius,
                           self.cavity_depth, self.density)
        m_solid = rho * np.pi * R**2 * h
        j_solid = m_solid * (R**2 / 4 + h**2 / 3)
        m_hole = rho * np.pi * a**2 * d
        j_hole = m_hole * (a**2 / 4 + d**2 / 12 + (h - d / 2) ** 2)
        return j_solid - j_hole + self.hardware_mass * self.accel_offset**2

    def wobble_ratio(self, omega):
        """a_w / F: rocking acceleration at accelerometer A per newton of axial force.

        The contents are taken to rock with the cup's body inertia only (the medium's share of
        the rocking inertia is left out), so the wobble frequency does not depend on the fill.
        """
        w = np.asarray(omega)
        ww = 2 * np.pi * self.wobble_hz
        lever = self.accel_offset * self.eccentricity / self.rocking_inertia
        return -(w**2) * lever / (ww**2 - 1j * w * ww / self.wobble_q - w**2)


@dataclass(frozen=True)
class Shaker:
    """An electrodynamic shaker with its power amplifier and a piezoelectric force gauge.

    Parameters
    ----------
    force_constant : float
        Armature force per volt of generator output in the amplifier's pass band (N/V):
        a 2 A/V transconductance amplifier into a 10 N/A voice coil.
    armature_mass : float
        Moving armature and table (kg).
    suspension_hz, suspension_q : float
        Resonance of the bare armature on its flexures and its quality factor (damped); loaded
        with the cup it drops to a few tens of Hz.
    gauge_stiffness, gauge_loss : float
        Axial stiffness of the force gauge (N/m) and its loss factor.
    highpass_hz, lowpass_hz : float
        First-order corners of the amplifier (AC coupling and bandwidth).
    """

    force_constant: float = 20.0
    armature_mass: float = 0.08
    suspension_hz: float = 60.0
    suspension_q: float = 2.0
    gauge_stiffness: float = 2.0e9
    gauge_loss: float = 2e-3
    highpass_hz: float = 2.0
    lowpass_hz: float = 30e3

    def __post_init__(self):
        _check_positive(self, "force_constant", "armature_mass", "suspension_hz",
                        "suspension_q", "gauge_stiffness", "highpass_hz", "lowpass_hz")
        if not (np.isfinite(self.gauge_loss) and self.gauge_loss >= 0):
            raise ValueError(f"`gauge_loss` must be >= 0, got {self.gauge_loss!r}.")

    def drive_force(self, omega):
        """Armature force per volt of drive, F_d/V, including the amplifier's corners."""
        w = np.asarray(omega)
        s = -1j * w
        wh, wl = 2 * np.pi * self.highpass_hz, 2 * np.pi * self.lowpass_hz
        return self.force_constant * (s / (s + wh)) * (wl / (s + wl))

    def cup_acceleration(self, omega, load_mass):
        """Axial acceleration of the cup per volt of drive, for a load M_c + M̃ (kg, complex)."""
        w = np.asarray(omega)
        s2 = -(w**2)
        ws = 2 * np.pi * self.suspension_hz
        m_a = self.armature_mass
        k_s = m_a * ws**2
        c_s = m_a * ws / self.suspension_q
        k_g = self.gauge_stiffness * (1 - 1j * self.gauge_loss)
        arm = m_a * s2 + k_s - 1j * w * c_s + k_g
        denom = arm * (k_g + load_mass * s2) / k_g - k_g
        x_c = self.drive_force(w) / denom
        return s2 * x_c


@dataclass
class CupRig:
    """Shaker + cup + medium: per-volt phasors of force, accel A, accel B (engineering units)."""

    shaker: Shaker = field(default_factory=Shaker)
    cup: Cup = field(default_factory=Cup)

    def response(self, omega, effective_mass):
        """Return (force, accel_a, accel_b) per volt of drive at `omega` for contents M̃."""
        load = self.cup.mass + effective_mass
        a = self.shaker.cup_acceleration(omega, load)
        force = load * a
        wob = self.cup.wobble_ratio(omega) * force
        return force, a + wob, a - wob
