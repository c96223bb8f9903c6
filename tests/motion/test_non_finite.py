"""A non-finite sample never reaches a control law: the joint holds, then resumes (issue 12).

Before, one NaN position fed to the PID made its derivative filter, and so every later
command, NaN for good.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from modbot.model.actuator import ActuatorSpec
from modbot.motion import JointMeasurement, JointReference, PneumaticJointModel, make_controller

DT = 1e-3
KINDS = ["pid", "pva", "smc", "ct"]
BAD = [math.nan, math.inf, -math.inf]


@pytest.fixture
def model(actuator: ActuatorSpec) -> PneumaticJointModel:
    return PneumaticJointModel(actuator, lower=0.0, upper=0.3, inertia=4.0)


def _sample(where: float, **changes: float) -> JointMeasurement:
    values = {"position": where, "pressure_a": 3e5, "pressure_b": 3e5, "acceleration": 0.0}
    values.update(changes)
    return JointMeasurement(**values)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("field", ["position", "pressure_a", "pressure_b", "acceleration"])
def test_a_non_finite_measurement_holds_the_valve_and_the_loop_resumes(
    model: PneumaticJointModel, kind: str, field: str
) -> None:
    rng = np.random.default_rng(7)
    twin = make_controller(kind, model, joint=0)  # the same law, never given a bad sample
    controller = make_controller(kind, model, joint=0)
    for c in (controller, twin):
        c.reset(0.1)
    centre = model.actuator.valve.command_centre_v
    reference = JointReference(0.15, 0.01)
    held = 0
    for tick in range(600):
        position = 0.1 + 0.05 * tick / 600 + rng.normal(0, 1e-5)
        bad = 200 <= tick < 210
        sample = _sample(position, **({field: BAD[tick % 3]} if bad else {}))
        command = controller.step(reference, sample, DT)
        assert math.isfinite(command)
        if bad:
            held += 1
            assert command == centre
            assert controller.hold_reason is not None and field in controller.hold_reason
        else:
            assert controller.hold_reason is None
            expected = twin.step(reference, sample, DT) if tick < 200 else None
            if expected is not None:
                assert command == expected
    assert controller.held_ticks == held == 10
    # After the gap the law runs again on good samples: it commands away from the centre
    # towards the reference, as it did before the gap.
    assert controller.last_command != centre


@pytest.mark.parametrize("kind", KINDS)
def test_non_finite_reference_or_time_step_holds(model: PneumaticJointModel, kind: str) -> None:
    controller = make_controller(kind, model, joint=0)
    controller.reset(0.1)
    centre = model.actuator.valve.command_centre_v
    for reference, dt in [(JointReference(math.nan), DT), (JointReference(0.2, math.inf), DT),
                          (JointReference(0.2, force_ff=math.nan), DT),
                          (JointReference(0.2), math.nan), (JointReference(0.2), 0.0),
                          (JointReference(0.2), -DT)]:
        assert controller.step(reference, _sample(0.1), dt) == centre
    assert controller.held_ticks == 6
    command = controller.step(JointReference(0.2), _sample(0.1), DT)
    assert math.isfinite(command) and command != centre


@pytest.mark.parametrize("kind", KINDS)
def test_random_streams_with_bad_samples_never_give_nan(
    model: PneumaticJointModel, kind: str
) -> None:
    """A battery of random streams, one bad sample in ten, extreme but finite values too."""
    rng = np.random.default_rng(11)
    low, high = model.actuator.valve.command_min_v, model.actuator.valve.command_max_v
    for _stream in range(20):
        controller = make_controller(kind, model, joint=0)
        controller.reset(0.1)
        for _tick in range(200):
            values = rng.uniform(-1, 1, 4) * [0.3, 1e6, 1e6, 50]
            if rng.random() < 0.1:
                values[rng.integers(4)] = rng.choice([math.nan, math.inf, -math.inf, 1e308])
            sample = JointMeasurement(*(float(v) for v in values))  # as a driver gives them
            reference = JointReference(float(rng.uniform(0, 0.3)), float(rng.normal(0, 0.5)))
            command = controller.step(reference, sample, DT)
            assert math.isfinite(command) and low <= command <= high
