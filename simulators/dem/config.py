"""Thresholds, defaults and the kernel parameter layout of the DEM engine (one place)."""

import os
from pathlib import Path

from analysis import paper

# indices into the kernels' float parameter vector P
DT, E_STAR, G_STAR, BETA, GAMMA_T, MU, MU_ROLL = 0, 1, 2, 3, 4, 5, 6
E_STAR_W, G_STAR_W, BETA_W, MU_W, MU_ROLL_W = 7, 8, 9, 10, 11
SKIN, GLOBAL_DAMP, GX, GY, GZ, ROLL_OMEGA, GLOBAL_DAMP_ROT = 12, 13, 14, 15, 16, 17, 18
N_PARAMS = 19
# rolling resistance is regularised below this relative angular speed (rad/s)
ROLL_OMEGA_C = 0.05

# tungsten (the paper's grains) and aluminium (the cup)
TUNGSTEN = {"young": 411e9, "poisson": 0.28, "density": paper.TUNGSTEN_DENSITY, "friction": 0.5}
ALUMINIUM = {"young": 70e9, "poisson": 0.33, "friction": 0.5}

# numba threads of the engine's step loop (`simulators.dem.engine.Simulation`, ``threads``):
# 1 the single-pass loop, ≥ 2 the parallel (slab) one (results the same bit for bit for any
# count ≥ 2: `kernels.run_steps`). One by default: on a machine shared by several jobs a
# second thread waits at every barrier
THREADS = int(os.environ.get("SHAKER_DAQ_DEM_THREADS", "1"))

# timestep as a fraction of the Rayleigh time, and the neighbour skin in diameters
DT_FRACTION = 0.15
SKIN_DIAMETERS = 0.1
# default restitution and tangential damping ratio η_t/η_n (LAMMPS' x_gamma_t = 1)
RESTITUTION = 0.5
TANGENTIAL_DAMPING = 1.0

# static equilibrium: kinetic energy relative to Σ m g d, and the largest unbalanced force
# relative to the mean contact force (grains then move ≲ 1e-4 m/s, far below δ/t_contact)
SETTLE_KE = 1e-8
SETTLE_FORCE = 1e-2

# the static criterion of a prepared packing (`simulators.dem.static`): the largest net force
# (and torque / radius) on any grain relative to its weight, the kinetic energy relative to the
# gravitational potential energy above the floor, and the mass fraction of grains without a
# contact (none can rest under gravity: they must be settled onto the packing)
STATIC_FORCE = 1e-4
STATIC_KINETIC = 1e-10
STATIC_LONELY = 1e-3
# whether `prepare` and `make_static` raise `NotStaticError` when the criterion is missed (True)
# or return the packing with its report (``provenance["static"]["static"]`` False)
REQUIRE_STATIC = True

# the cup of the paper: 2.54 cm diameter, 3.07 cm deep
CUP_RADIUS = paper.CAVITY_RADIUS
CUP_HEIGHT = paper.CAVITY_DEPTH
# real grains: equal-volume spheres of ≈ 164 µm diameter
REAL_GRAIN_DIAMETER = 164e-6


def cache_dir():
    """Packing cache: $SHAKER_DAQ_CACHE/packings or ~/.cache/shaker-daq/packings."""
    root = os.environ.get("SHAKER_DAQ_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "shaker-daq"
    return base / "packings"


def bench_dir():
    """The LAMMPS reference packings (`shared/bench/lammps` beside the project, README there):
    $SHAKER_DAQ_BENCH, else ``../shared/bench/lammps`` relative to the project root."""
    root = os.environ.get("SHAKER_DAQ_BENCH")
    return Path(root) if root else Path(__file__).resolve().parents[3] / "shared" / "bench" / "lammps"
