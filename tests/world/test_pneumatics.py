"""The pneumatic servo-positioner against first principles (textbook estimates, not fits)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modbot.model.actuator import ActuatorSpec, FrictionSpec
from modbot.world import kernel as col
from modbot.world.kernel import (
    ATMOSPHERE,
    GAS_CONSTANT,
    ISO_REFERENCE_DENSITY,
    LAMINAR_RATIO,
    TEMPERATURE,
    centred_equilibrium_pressure,
    iso6358_flow,
)

from .pneumatic_bench import OneJoint, dgpil32

FRICTIONLESS = FrictionSpec(static=0.0, coulomb=0.0, viscous=0.0, stribeck_velocity=0.01)


def test_valve_conductance_gives_the_nominal_700_l_per_min(dgpil: ActuatorSpec) -> None:
    # MPYE nominal flow: 6 bar gauge in, 1 bar drop, in normal litres per minute.
    valve = dgpil.valve
    p1 = 6e5 + ATMOSPHERE
    mass_flow = iso6358_flow(
        valve.sonic_conductance_m3_per_s_pa, valve.critical_pressure_ratio, p1, p1 - 1e5
    )
    normal_l_per_min = mass_flow / ISO_REFERENCE_DENSITY * 1e3 * 60
    assert normal_l_per_min == pytest.approx(700, rel=0.01)


def test_flow_is_choked_below_b_and_continuous_at_both_branch_points() -> None:
    c, b, p1 = 2.75e-8, 0.3, 7e5
    choked = c * ISO_REFERENCE_DENSITY * p1
    assert iso6358_flow(c, b, p1, 0.1 * p1) == pytest.approx(choked)
    for ratio in (b, LAMINAR_RATIO):
        below = iso6358_flow(c, b, p1, (ratio - 1e-9) * p1)
        above = iso6358_flow(c, b, p1, (ratio + 1e-9) * p1)
        assert above == pytest.approx(below, rel=1e-5)
    assert iso6358_flow(c, b, p1, p1) == 0.0


def test_centred_valve_rest_pressure_balances_the_two_leaks() -> None:
    c, b, supply = 2.75e-8, 0.3, 6e5 + ATMOSPHERE
    rest = centred_equilibrium_pressure(b, supply)
    assert ATMOSPHERE < rest < supply
    assert iso6358_flow(c, b, supply, rest) == pytest.approx(
        iso6358_flow(c, b, rest, ATMOSPHERE), rel=1e-9
    )


def test_spool_follows_a_step_as_a_first_order_lag(dgpil: ActuatorSpec) -> None:
    bench = OneJoint(dgpil, inertia=1e9)  # piston effectively blocked
    tau = dgpil.valve.spool_time_constant_s
    bench.run(10.0, round(tau / bench.dt) * bench.dt)
    assert bench.state[0, col.SPOOL] == pytest.approx(1 - math.exp(-1), rel=1e-9)


@pytest.mark.parametrize("supply_bar", [4.0, 6.0, 8.0])
def test_static_force_of_a_blocked_piston_is_area_times_supply(supply_bar: float) -> None:
    # 0 V: chamber B at supply, A vented; the lower stop blocks the piston.
    spec = dgpil32(
        supply_pressure_pa=supply_bar * 1e5,
        valve=dgpil32().valve.model_copy(update={"leakage_fraction": 0.0}),
    )
    bench = OneJoint(spec, q=0.0)
    bench.run(0.0, 0.5)
    theoretical = spec.effective_area * supply_bar * 1e5  # 483 N at 6 bar for a 32 mm bore
    assert -bench.force == pytest.approx(theoretical, rel=1e-3)
    assert bench.position[0] == 0.0
    if supply_bar == 6.0:
        assert theoretical == pytest.approx(483, abs=0.5)


def test_static_force_with_valve_leakage_stays_within_the_leak_fraction(
    dgpil: ActuatorSpec,
) -> None:
    bench = OneJoint(dgpil, q=0.0)
    bench.run(0.0, 0.5)
    nominal = dgpil.nominal_force
    # The closed edges leak 0.5 % of C: the vented chamber is held a little above atmosphere.
    assert nominal * 0.97 < -bench.force < nominal


def test_full_valve_slew_speed_matches_the_choked_exhaust_estimate() -> None:
    # A long frictionless stroke so the speed settles. In steady state the exhausting
    # chamber's pressure is constant: α·p·A·v = α_out·R·T·ṁ_out with ṁ_out = C·ρ0·p (choked),
    # so v = (α_out/α)·C·ρ0·R·T/A, independent of the pressure.
    spec = dgpil32(friction=FRICTIONLESS)
    bench = OneJoint(spec, lower=0.0, upper=3.0, q=0.0, inertia=4.0)
    log = bench.run(10.0, 1.2)
    estimate = (
        spec.polytropic_out
        / spec.polytropic_volume
        * spec.valve.sonic_conductance_m3_per_s_pa
        * ISO_REFERENCE_DENSITY
        * GAS_CONSTANT
        * TEMPERATURE
        / spec.effective_area
    )
    middle = log[(log[:, 1] > 1.0) & (log[:, 1] < 2.0)]
    assert len(middle) > 100
    exhaust_choked = (middle[:, 4] + ATMOSPHERE) * spec.valve.critical_pressure_ratio > ATMOSPHERE
    assert exhaust_choked.all()
    assert np.mean(middle[:, 2]) == pytest.approx(estimate, rel=0.05)


def test_natural_frequency_at_mid_stroke_matches_the_air_spring() -> None:
    # Closed chambers act as springs: k = n·A²·(pa/Va + pb/Vb), f = √(k/m)/2π,
    # with n between isothermal (1) and adiabatic (1.4); ≈ 6 Hz for 4 kg and 15 cm³.
    spec = dgpil32(friction=FRICTIONLESS)
    mass = 4.0
    bench = OneJoint(spec, q=0.15, inertia=mass)
    bench.push(20.0, 0.02)
    log = bench.run(5.0, 2.0)
    swing = log[300:, 1] - np.mean(log[300:, 1])
    crossings = np.flatnonzero(np.diff(np.sign(swing)) != 0)
    measured = 1.0 / (2 * np.mean(np.diff(crossings)) * bench.dt)
    pa, pb = log[-1, 3] + ATMOSPHERE, log[-1, 4] + ATMOSPHERE
    area, q = spec.effective_area, log[-1, 1]
    va, vb = spec.dead_volume_a_m3 + area * q, spec.dead_volume_b_m3 + area * (0.3 - q)

    def frequency(n: float) -> float:
        return math.sqrt(n * area**2 * (pa / va + pb / vb) / mass) / (2 * math.pi)

    assert frequency(1.0) < measured < frequency(1.4)
    assert measured == pytest.approx(frequency(spec.polytropic_volume), rel=0.05)


def test_static_friction_holds_below_breakaway_without_chattering(dgpil: ActuatorSpec) -> None:
    bench = OneJoint(dgpil, q=0.15)
    bench.push(0.9 * dgpil.friction.static, 0.5)
    log = bench.run(5.0, 0.5)
    # Stuck exactly: not a creep, not a limit cycle of tiny velocity reversals.
    assert np.all(log[:, 2] == 0.0)


def test_friction_breaks_away_above_the_static_force(dgpil: ActuatorSpec) -> None:
    bench = OneJoint(dgpil, q=0.15, inertia=1.0)
    bench.push(1.5 * dgpil.friction.static, 0.05)
    log = bench.run(5.0, 0.05)
    assert log[-1, 1] > 0.15 + 1e-4
    assert np.all(log[:, 2] >= 0.0)  # the push wins in its direction: no velocity reversal


def test_hard_stops_hold_and_every_impact_is_counted(dgpil: ActuatorSpec) -> None:
    bench = OneJoint(dgpil, q=0.15)
    log = bench.run(10.0, 1.0)
    assert log[:, 1].max() <= 0.3
    assert log[-1, 1] == 0.3
    assert log[-1, 2] == 0.0
    assert bench.counters[0, col.HARD_STOP_HITS] >= 1
    assert bench.counters[0, col.CUSHION_ENTRIES] >= 1
    # Coming back out and in again counts again.
    hits = bench.counters[0, col.HARD_STOP_HITS]
    bench.run(0.0, 0.4)
    assert bench.position[0] == 0.0
    assert bench.counters[0, col.HARD_STOP_HITS] > hits


def test_cushioning_slows_the_arrival_at_the_stop() -> None:
    def impact_speed(cushioning_length: float) -> float:
        bench = OneJoint(dgpil32(cushioning_length=cushioning_length), q=0.0, inertia=1.0)
        bench.run(7.0, 0.6)
        return float(bench.state[0, col.IMPACT_SPEED_MAX])

    free = impact_speed(0.0)
    cushioned = impact_speed(0.02)
    assert 0.0 < cushioned < 0.7 * free


@pytest.mark.parametrize("speed_in_hit_speeds, hits", [(0.5, 0), (2.0, 1)])
def test_a_slow_arrival_at_a_stop_is_contact_not_impact(
    dgpil: ActuatorSpec, speed_in_hit_speeds: float, hits: int
) -> None:
    # Arriving slower than one position count per control cycle is contact, not a hit.
    bench = OneJoint(dgpil, q=0.3 - 1e-5, friction_scale=0.0, inertia=50.0)
    bench.velocity[0] = speed_in_hit_speeds * bench.params[0, col.HIT_SPEED]
    log = bench.run(5.0, 0.005)
    assert log[:, 1].max() == 0.3
    assert bench.counters[0, col.HARD_STOP_HITS] == hits


def test_rotary_variant_gives_torque_displacement_times_pressure() -> None:
    displacement = 2.0e-5  # m³/rad
    spec = dgpil32(
        kind="pneumatic_rotary",
        effective_area=displacement,
        dead_volume_a_m3=5e-6,
        dead_volume_b_m3=5e-6,
        cushioning_length=0.05,
        friction=FrictionSpec(static=0.5, coulomb=0.3, viscous=0.2, stribeck_velocity=0.05),
        valve=dgpil32().valve.model_copy(update={"leakage_fraction": 0.0}),
    )
    bench = OneJoint(spec, lower=-math.pi / 2, upper=math.pi / 2, q=0.0, inertia=0.02)
    log = bench.run(10.0, 0.6)
    assert log[-1, 1] == pytest.approx(math.pi / 2)
    assert bench.force == pytest.approx(displacement * spec.supply_pressure_pa, rel=1e-3)
    assert log[:, 2].max() > 1.0  # it did swing, rad/s


def test_the_compiled_flow_law_uses_the_shared_air_constants() -> None:
    """world/kernel.py compiles modbot.model.air into numba's cache; a stale cache shows here."""
    from modbot.model import air

    conductance, critical_ratio, upstream = 1.0e-8, 0.3, 6.0e5
    choked = iso6358_flow(conductance, critical_ratio, upstream, air.ATMOSPHERE)
    assert choked == pytest.approx(conductance * air.ISO_REFERENCE_DENSITY * upstream, rel=1e-12)
