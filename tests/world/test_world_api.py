"""The world's and the drivers' public names are a promise to the motion and agent layers."""

import modbot.drivers
import modbot.world


def test_world_and_driver_names_are_pinned() -> None:
    assert sorted(modbot.world.__all__) == [
        "SensorReading",
        "SimulatedWorld",
        "WorldConfigurationError",
    ]
    assert sorted(modbot.drivers.__all__) == [
        "Driver",
        "DriverFault",
        "JointReading",
        "SensorGap",
        "SimDriver",
    ]
    for module in (modbot.world, modbot.drivers):
        for name in module.__all__:
            assert hasattr(module, name), name
