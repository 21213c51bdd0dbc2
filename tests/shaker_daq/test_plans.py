"""Frequency plans: validation per branch, serialisation, adaptive refinement on closed forms."""

import math

import numpy as np
import pytest

from shaker_daq.plans import (
    AdaptivePlan,
    LinearPlan,
    ListPlan,
    LogPlan,
    make_plan,
    plan_from_dict,
)


# -- static plans as data (STYLE.md item 6: list(plan) == [...]) --------------------------
def test_linear_plan_points():
    assert list(LinearPlan(100.0, 200.0, 5)) == [100.0, 125.0, 150.0, 175.0, 200.0]


def test_log_plan_points():
    assert np.allclose(list(LogPlan(10.0, 1000.0, 3)), [10.0, 100.0, 1000.0])


def test_list_plan_keeps_order():
    assert list(ListPlan([300.0, 100.0, 200.0])) == [300.0, 100.0, 200.0]


def test_from_step_half_hertz_grid():
    plan = LinearPlan.from_step(2500.0, 3500.0, 0.5)
    assert plan.points == 2001
    assert list(plan)[:3] == [2500.0, 2500.5, 2501.0]


def test_static_plans_have_no_second_batch():
    plan = LinearPlan(100.0, 200.0, 3)
    assert plan.next(np.array([100.0, 150.0, 200.0]), np.ones(3)).size == 0


@pytest.mark.parametrize("plan", [
    LinearPlan(100.0, 200.0, 7), LogPlan(1.0, 1e4, 9), ListPlan([5.0, 1.0, 3.0]),
    AdaptivePlan(2500.0, 3500.0, coarse_points=51, points_per_width=12),
])
def test_roundtrip_dict(plan):
    d = plan.to_dict()
    assert d["kind"] == plan.kind
    again = plan_from_dict(d)
    assert again == plan
    assert np.array_equal(again.initial(), plan.initial())


# -- validation: one test per branch ----------------------------------------------------
@pytest.mark.parametrize("cls", [LinearPlan, LogPlan, AdaptivePlan])
def test_start_not_below_stop(cls):
    with pytest.raises(ValueError, match=r"`start_hz` \(5000 Hz\) must be less than `stop_hz`"):
        cls(5000.0, 100.0, 10) if cls is not AdaptivePlan else cls(5000.0, 100.0)
    with pytest.raises(ValueError, match="must be less than"):
        cls(100.0, 100.0, 10) if cls is not AdaptivePlan else cls(100.0, 100.0)


@pytest.mark.parametrize("cls", [LinearPlan, LogPlan])
def test_negative_frequency(cls):
    with pytest.raises(ValueError, match="`start_hz` must be a positive frequency"):
        cls(-10.0, 100.0, 10)


def test_zero_frequency():
    with pytest.raises(ValueError, match="positive"):
        LinearPlan(0.0, 100.0, 10)


@pytest.mark.parametrize("bad", [math.nan, float("nan")])
def test_nan_frequency(bad):
    with pytest.raises(ValueError, match="`stop_hz` is NaN"):
        LinearPlan(100.0, bad, 10)
    with pytest.raises(ValueError, match="NaN"):
        ListPlan([100.0, bad])


def test_infinite_frequency():
    with pytest.raises(ValueError, match="finite"):
        LogPlan(100.0, math.inf, 10)


def test_non_number():
    with pytest.raises(ValueError, match="must be a number"):
        LinearPlan("a lot", 100.0, 10)


@pytest.mark.parametrize("points", [0, 1, -3])
def test_too_few_points(points):
    with pytest.raises(ValueError, match="`points` must be at least 2"):
        LinearPlan(100.0, 200.0, points)


def test_points_must_be_integer():
    with pytest.raises(ValueError, match="`points` must be an integer"):
        LinearPlan(100.0, 200.0, 2.5)


def test_empty_list_plan():
    with pytest.raises(ValueError, match="`frequencies_hz` is empty"):
        ListPlan([])


def test_duplicate_list_plan():
    with pytest.raises(ValueError, match="duplicate"):
        ListPlan([100.0, 100.0])


def test_outside_generator_range():
    with pytest.raises(ValueError, match="outside the generator's range"):
        LinearPlan(100.0, 3e7, 10).check_range(1e-6, 20e6)
    assert LinearPlan(100.0, 2e7, 10).check_range(1e-6, 20e6) is not None


def test_bad_step():
    with pytest.raises(ValueError, match="`step_hz` must be positive"):
        LinearPlan.from_step(100.0, 200.0, 0.0)
    with pytest.raises(ValueError, match="wider than the span"):
        LinearPlan.from_step(100.0, 200.0, 500.0)


@pytest.mark.parametrize("kw, msg", [
    ({"coarse_points": 2}, "coarse_points"), ({"points_per_width": 1}, "points_per_width"),
    ({"span_widths": 0.5}, "span_widths"), ({"prominence": 1.5}, "prominence"),
])
def test_adaptive_options(kw, msg):
    with pytest.raises(ValueError, match=msg):
        AdaptivePlan(100.0, 200.0, **kw)


def test_make_plan_unknown_kind():
    with pytest.raises(ValueError, match="`plan` must be one of"):
        make_plan("spiral", 1.0, 2.0, 3)


def test_unknown_kind_in_dict():
    with pytest.raises(ValueError, match="unknown plan kind"):
        plan_from_dict({"kind": "spiral"})


# -- adaptive refinement against a closed-form resonance --------------------------------
def _oscillator(f0, q, noise=0.0, seed=0):
    """Acceleration of a damped oscillator, a ∝ ω²/(ω_R² − ω²) with ω_R = ω₀(1 − i/2Q)."""
    wr = 2 * np.pi * f0 * (1 - 0.5j / q)
    rng = np.random.default_rng(seed)

    def measure(f):
        w = 2 * np.pi * f
        eps = noise * (rng.normal() + 1j * rng.normal())
        return w**2 / (wr**2 - w**2) * (1 + eps)

    return measure


@pytest.mark.parametrize("offset", [0.0, 2.5, 4.9])
def test_adaptive_resolves_high_q_peak(offset):
    f0, q = 3014.0 + offset, 1004.0
    plan = AdaptivePlan(2500.0, 3500.0)
    f, r = plan.run(_oscillator(f0, q, noise=1e-3))
    width = f0 / q  # half-power width of the oscillator (closed form)
    inside = np.count_nonzero(np.abs(f - f0) <= width / 2)
    assert inside >= 10
    assert len(f) < 2001 / 5
    (peak,) = plan.peaks(f, r)
    assert abs(peak["f0"] - f0) < 0.05 * width
    assert peak["f0"] / peak["width"] == pytest.approx(q, rel=0.02)


def test_adaptive_two_modes_each_resolved():
    m1, m2 = _oscillator(2600.0, 46.0), _oscillator(3300.0, 20.0)
    plan = AdaptivePlan(1500.0, 4500.0, coarse_points=61)
    f, r = plan.run(lambda x: m1(x) + 0.5 * m2(x))
    peaks = plan.peaks(f, r)
    assert len(peaks) == 2
    assert all(p["resolved"] for p in peaks)


def test_adaptive_replay_is_deterministic():
    meas = _oscillator(3014.0, 1004.0)
    a = AdaptivePlan(2500.0, 3500.0)
    f1, r1 = a.run(meas)
    b = AdaptivePlan(2500.0, 3500.0)
    batch, seen = b.initial(), 0
    while len(batch):
        assert np.array_equal(batch, f1[seen:seen + len(batch)])
        seen += len(batch)
        batch = b.next(f1[:seen], r1[:seen])
    assert seen == len(f1)


def test_default_range_is_the_drivers():
    # one declaration: the plan's default check is the generator driver's 1 µHz–30 MHz
    from instruments.generator import FREQUENCY_RANGE

    assert FREQUENCY_RANGE == (1e-6, 30e6)  # Keysight 33522B sine range
    with pytest.raises(ValueError, match="outside the generator's range"):
        LinearPlan(100.0, 35e6, 10).check_range()


def test_absurd_point_counts_are_refused():
    # a mistyped count would otherwise fill memory mid-run (1e8 points: MemoryError)
    with pytest.raises(ValueError, match="`points` = 100000000 is more than 1000000"):
        LinearPlan(100.0, 1e4, 100_000_000)
    with pytest.raises(ValueError, match="gives 99000001 points"):
        LinearPlan.from_step(100.0, 1e4, 1e-4)
    assert LinearPlan(100.0, 1e4, 1_000_000).points == 1_000_000
