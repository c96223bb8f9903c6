"""A module's hardware as its agents see it: the driver, the stop latch and the port pins.

The resource agent owns the module's `Driver` and hands its control loop a `GuardedDriver`
around it: the loop reads and commands the hardware only through this object (a direct call
in-process, no message per tick), and the resource agent's ``stop`` skill latches it so that
no control law can open the valve again until the latch is released. The guard adds no
control law; it only refuses what a stopped module must not do.

`PortSensing` is what hardware that senses its ports offers (the orientation pins and the
neighbour ids of the thesis's auxiliary modules): the current `ModuleReport` and a way to be
told when it changes (a module plugged in or pulled out next to this one).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Protocol, runtime_checkable

from modbot.drivers import Driver, JointReading
from modbot.model import ModuleReport


@runtime_checkable
class PortSensing(Protocol):
    """Hardware that reports what its ports sense, and calls back when that changes."""

    def port_report(self) -> ModuleReport:
        """What the module's ports sense now."""
        ...

    def watch_ports(self, callback: Callable[[ModuleReport], None]) -> None:
        """Call ``callback(report)`` (from any thread) whenever the ports sense a change."""
        ...


class GuardedDriver:
    """The module's driver with a stop latch: while stopped, valve commands centre the valve."""

    def __init__(self, driver: Driver) -> None:
        self.driver = driver
        self._stopped = threading.Event()

    @property
    def stopped(self) -> bool:
        return self._stopped.is_set()

    def latch_stop(self) -> None:
        """Centre the valve now and keep it centred until `release`."""
        self._stopped.set()
        self.driver.stop()

    def release(self) -> None:
        """Let valve commands through again."""
        self._stopped.clear()

    def read_sensors(self) -> JointReading:
        return self.driver.read_sensors()

    def set_valve(self, volts: float) -> None:
        if self._stopped.is_set():
            self.driver.stop()
        else:
            self.driver.set_valve(volts)

    def stop(self) -> None:
        self.driver.stop()
