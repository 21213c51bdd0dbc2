"""The scaling benchmark's helpers (`benchmarks/bench_scaling.py`): the power-law fit and the
sub-packing cut, on synthetic data (fast)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from simulators.dem import read_lammps_data

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("bench_scaling",
                                               ROOT / "benchmarks" / "bench_scaling.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

HEAD = """LAMMPS data file (hand made)

{n} atoms
1 atom types

0 0.01 xlo xhi
0 0.01 ylo yhi
0 0.01 zlo zhi

Atoms # sphere

"""


def test_power_law_fit_recovers_exponent():
    n = np.geomspace(1e3, 2e4, 5)
    p, a = bench.power_law_fit(n, 3e-7 * n ** (4 / 3))
    assert p == pytest.approx(4 / 3, abs=1e-12)
    assert a == pytest.approx(3e-7, rel=1e-10)
    # 5 % multiplicative noise over a factor 20 in n: the slope's error is ~ 0.05 / ln 20
    rng = np.random.default_rng(0)
    y = 2.0 * n**2 * np.exp(0.05 * rng.standard_normal(len(n)))
    p, _ = bench.power_law_fit(n, y)
    assert abs(p - 2.0) < 0.05
    with pytest.raises(ValueError):
        bench.power_law_fit([1000.0], [1.0])
    with pytest.raises(ValueError):
        bench.power_law_fit([1000.0, 2000.0], [1.0, 0.0])


def test_sub_packing_cuts(tmp_path):
    rng = np.random.default_rng(1)
    x = rng.uniform(0.001, 0.009, (20, 3))
    rows = [f"{i + 1} 1 0.001 19300 {p[0]} {p[1]} {p[2]} 0 0 0" for i, p in enumerate(x)]
    src = tmp_path / "src.data"
    src.write_text(HEAD.format(n=20) + "\n".join(rows) + "\n")
    out = tmp_path / "cut.data"
    z, walls = bench.sub_packing_file(src, 7, out)
    pk = read_lammps_data(out, walls=walls)
    assert pk.n_particles == 7
    assert z == pytest.approx(np.sort(x[:, 2])[6])
    assert np.allclose(np.sort(pk.positions[:, 2]), np.sort(x[:, 2])[:7])
    assert len(walls) == 5
    s, walls = bench.sub_packing_file(src, 7, out, "similar")
    pk = read_lammps_data(out, walls=walls)
    size = np.array([0.01, 0.01, x[:, 2].max() + 0.0005])
    t = np.max(x / size, axis=1)
    assert pk.n_particles == 7 and s == pytest.approx(np.sort(t)[6])
    assert np.all(np.max(pk.positions / size, axis=1) <= s + 1e-15)
    assert sorted(w["name"] for w in walls) == ["bottom", "x_lo", "y_lo"]
    with pytest.raises(ValueError):
        bench.sub_packing_file(src, 21, out)
