"""The pneumatic servo-positioner of one joint, as compiled scalar physics.

The chain the seed describes (§2.1.4): valve voltage → spool position → mass flow through
each valve edge → chamber pressures → piston force A·(pa − pb). Each piece is a small
`@njit` function so that the joint-space integrator (`modbot.world.integrator`) can call it
10 000 times per simulated second without leaving compiled code. Pressures here are
ABSOLUTE (the gas laws need them); the public world converts to gauge at its boundary.

Models, with the reason for each choice:
- spool: first-order lag toward the commanded position, integrated exactly (an exponential
  step), so it is stable at any step size; its position saturates at ±1 (full opening),
  which is where the command range 0–10 V maps to.
- edges: a 5/3 closed-centre spool with overlap (no flow while |spool| < overlap) and a
  leakage conductance on every edge (so a centred valve settles both chambers at one
  pressure between supply and atmosphere, as a real critically-lapped spool does).
- flow: ISO 6358-1:2013 — choked below the critical pressure ratio b, an elliptic
  subsonic branch above it, and the standard's linear (laminar) branch for r > 0.999 which
  removes the infinite slope of the elliptic branch at r → 1 (that slope is what makes
  explicit schemes chatter near equilibrium).
- chambers: polytropic energy balance (Richer & Hurmuzlu 2000):
  ṗ = R·T/V·(α_in·ṁ_in − α_out·ṁ_out) − α·p·V̇/V, integrated linearly implicitly
  (one Rosenbrock–Euler step with a numerical slope), which is L-stable for the small
  end-of-stroke volumes where the system is stiffest.
- cushioning: inside the last `cushioning_length` of travel the chamber being compressed
  can only exhaust through the cushioning throttle (in series with the valve edge), while
  it still fills freely through the cushion's check valve — the Festo PPV arrangement.
"""

from __future__ import annotations

import math

from numba import njit

GAS_CONSTANT = 287.05
"""Specific gas constant of dry air, J/(kg·K)."""
TEMPERATURE = 293.15
"""Supply and chamber temperature, K (chambers treated as isothermal for the flow law)."""
ATMOSPHERE = 101_325.0
"""Absolute pressure of the exhaust, Pa."""
ISO_REFERENCE_DENSITY = 1.185
"""ρ0 of ISO 6358 / ISO 8778 (20 °C, 100 kPa, 65 % RH), kg/m³."""
LAMINAR_RATIO = 0.999
"""Pressure ratio above which ISO 6358-1:2013 makes the flow linear in Δp."""
MIN_PRESSURE = 1_000.0
"""Absolute pressure floor, Pa: a chamber cannot hold less than vacuum (guards the solver)."""


@njit(cache=True)
def spool_target(volts: float, v_min: float, v_centre: float, v_max: float) -> float:
    """Normalised spool position commanded by a voltage: −1 at v_min, 0 at centre, +1 at v_max."""
    if volts >= v_centre:
        target = (volts - v_centre) / (v_max - v_centre)
    else:
        target = (volts - v_centre) / (v_centre - v_min)
    return min(1.0, max(-1.0, target))


@njit(cache=True)
def edge_opening(spool_travel: float, overlap: float, leakage: float) -> float:
    """Fraction of the full conductance open on an edge the spool moves `spool_travel` toward.

    `spool_travel` ≤ 0 means the spool moves away from that edge: only the leakage remains.
    """
    travel = (spool_travel - overlap) / (1.0 - overlap)
    travel = min(1.0, max(0.0, travel))
    return leakage + (1.0 - leakage) * travel


@njit(cache=True)
def iso6358_flow(conductance: float, critical_ratio: float, p_up: float, p_down: float) -> float:
    """Mass flow (kg/s) through an orifice of sonic conductance C (m³/(s·Pa)), p_up ≥ p_down."""
    ratio = p_down / p_up
    choked = conductance * ISO_REFERENCE_DENSITY * p_up
    if ratio <= critical_ratio:
        return choked
    if ratio <= LAMINAR_RATIO:
        x = (ratio - critical_ratio) / (1.0 - critical_ratio)
        return choked * math.sqrt(1.0 - x * x)
    x = (LAMINAR_RATIO - critical_ratio) / (1.0 - critical_ratio)
    return choked * math.sqrt(1.0 - x * x) * (1.0 - ratio) / (1.0 - LAMINAR_RATIO)


@njit(cache=True)
def signed_flow(conductance: float, critical_ratio: float, p_from: float, p_to: float) -> float:
    """Mass flow from `p_from` to `p_to`, negative when the pressure difference reverses it."""
    if p_from >= p_to:
        return iso6358_flow(conductance, critical_ratio, p_from, p_to)
    return -iso6358_flow(conductance, critical_ratio, p_to, p_from)


@njit(cache=True)
def series_conductance(c1: float, c2: float) -> float:
    """Conductance of two orifices in series, ISO 6358-3 rule 1/C³ = 1/C1³ + 1/C2³."""
    return (c1**-3 + c2**-3) ** (-1.0 / 3.0)


@njit(cache=True)
def chamber_inflow(
    pressure: float,
    supply_conductance: float,
    exhaust_conductance: float,
    throttle_conductance: float,
    critical_ratio: float,
    supply_pressure: float,
) -> tuple[float, float]:
    """(ṁ_in, ṁ_out) of a chamber fed by a supply edge and an exhaust edge, both ≥ 0.

    `throttle_conductance` > 0 puts the cushioning throttle in series with every outflow.
    """
    inflow = 0.0
    outflow = 0.0
    for edge in range(2):
        c = supply_conductance if edge == 0 else exhaust_conductance
        p_source = supply_pressure if edge == 0 else ATMOSPHERE
        if pressure >= p_source:
            if throttle_conductance > 0.0:
                c = series_conductance(c, throttle_conductance)
            outflow += iso6358_flow(c, critical_ratio, pressure, p_source)
        else:
            inflow += iso6358_flow(c, critical_ratio, p_source, pressure)
    return inflow, outflow


@njit(cache=True)
def chamber_pressure_rate(
    pressure: float,
    volume: float,
    volume_rate: float,
    supply_conductance: float,
    exhaust_conductance: float,
    throttle_conductance: float,
    critical_ratio: float,
    supply_pressure: float,
    polytropic_in: float,
    polytropic_out: float,
    polytropic_volume: float,
) -> float:
    """ṗ of one chamber (Pa/s): polytropic filling/emptying plus the work of the piston."""
    inflow, outflow = chamber_inflow(
        pressure,
        supply_conductance,
        exhaust_conductance,
        throttle_conductance,
        critical_ratio,
        supply_pressure,
    )
    gas = GAS_CONSTANT * TEMPERATURE / volume
    return (
        gas * (polytropic_in * inflow - polytropic_out * outflow)
        - polytropic_volume * pressure * volume_rate / volume
    )


@njit(cache=True)
def chamber_pressure_step(
    pressure: float,
    dt: float,
    volume: float,
    volume_rate: float,
    supply_conductance: float,
    exhaust_conductance: float,
    throttle_conductance: float,
    critical_ratio: float,
    supply_pressure: float,
    polytropic_in: float,
    polytropic_out: float,
    polytropic_volume: float,
) -> float:
    """One linearly implicit (Rosenbrock–Euler) step of the chamber pressure."""
    rate = chamber_pressure_rate(
        pressure,
        volume,
        volume_rate,
        supply_conductance,
        exhaust_conductance,
        throttle_conductance,
        critical_ratio,
        supply_pressure,
        polytropic_in,
        polytropic_out,
        polytropic_volume,
    )
    h = 1e-6 * pressure + 1e-3
    slope = (
        chamber_pressure_rate(
            pressure + h,
            volume,
            volume_rate,
            supply_conductance,
            exhaust_conductance,
            throttle_conductance,
            critical_ratio,
            supply_pressure,
            polytropic_in,
            polytropic_out,
            polytropic_volume,
        )
        - rate
    ) / h
    # Only the damping part of the slope is treated implicitly; a positive slope (adiabatic
    # compression) is physical growth and stays explicit.
    slope = min(slope, 0.0)
    return max(MIN_PRESSURE, pressure + dt * rate / (1.0 - dt * slope))


@njit(cache=True)
def centred_equilibrium_pressure(critical_ratio: float, supply_pressure: float) -> float:
    """Absolute pressure a closed chamber settles at behind a centred, leaking valve.

    With equal leakage on the supply and exhaust edges the chamber is at rest when the two
    leak flows cancel. Both flows scale with the same conductance, so the balance depends
    only on b and the supply; bisection on it (monotonic in the chamber pressure).
    """
    c = 1e-8
    low = ATMOSPHERE
    high = supply_pressure
    for _ in range(80):
        mid = 0.5 * (low + high)
        inflow = iso6358_flow(c, critical_ratio, supply_pressure, mid)
        outflow = iso6358_flow(c, critical_ratio, mid, ATMOSPHERE)
        if inflow > outflow:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)
