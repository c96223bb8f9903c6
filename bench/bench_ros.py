"""The ROS 2 bridge's cost: added latency (telemetry → DDS sample) and CPU per robot.

Figures, each with its anchor measured in the same run, on DDS loopback (127.0.0.1,
multicast off) in one process:

* **latency**: from a module's telemetry sample published on the platform (the last of a
  cycle of three modules) to the ``/joint_states`` sample arriving at a DDS reader, median
  and p99 — against the anchor, a bare cyclonedds ``JointState`` write → the same kind of
  reader (ratio = bridge / bare);
* **CPU per 1 kHz robot**: the process CPU time while three modules' telemetry streams at
  the controllers' 100 Hz (what a robot whose loops run at 1 kHz publishes) for a fixed
  wall time, with the bridge minus without it (the same publishing, no bridge), as a
  percentage of one core.

    python bench/bench_ros.py [--quick] [--json]

Every loop is bounded in count and time; the machine's load average is reported with the
figures, since other work on the machine moves them.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import threading
import time
from typing import Any

from cyclonedds.core import Listener
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from modbot.agents import InProcessNetwork, InProcessTransport, Platform
from modbot.agents.clock import run_realtime
from modbot.mechatronic import names
from modbot.model import load
from modbot.model.examples import example_path
from modbot.ros import dds
from modbot.ros.bridge import BridgeOptions, RosBridge

DOMAIN = 150 + os.getpid() % 50
MODULES = ("z", "x", "y")


class Arrivals:
    """A DDS reader's samples, timestamped on arrival (listener thread)."""

    def __init__(self) -> None:
        self.times: dict[int, int] = {}
        self.lock = threading.Lock()

    def listener(self) -> Listener:
        def on_data_available(reader: Any) -> None:
            now = time.perf_counter_ns()
            for sample in reader.take(N=64):
                stamp = sample.header.stamp
                with self.lock:
                    self.times[stamp.sec * 1_000_000_000 + stamp.nanosec] = now

        return Listener(on_data_available=on_data_available)


def _percentiles(values: list[float]) -> dict[str, float]:
    ordered = sorted(values)
    return {
        "median_us": statistics.median(ordered),
        "p99_us": ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))],
    }


def bare_latency(count: int) -> list[float]:
    """The anchor: a JointState written with cyclonedds by one participant, to a reader of
    another in this process (as the bridge's writer and the bench's reader are)."""
    sender, receiver = DomainParticipant(DOMAIN), DomainParticipant(DOMAIN)
    arrivals = Arrivals()
    _reader = DataReader(
        receiver, Topic(receiver, "rt/bench_bare", dds.JointState), qos=dds.STREAM_QOS,
        listener=arrivals.listener(),
    )
    writer = DataWriter(
        sender, Topic(sender, "rt/bench_bare", dds.JointState), qos=dds.STREAM_QOS
    )
    time.sleep(0.5)  # discovery
    sent: dict[int, int] = {}
    for k in range(count):
        message = dds.JointState(
            header=dds.Header(stamp=dds.Time(sec=0, nanosec=k)),
            name=["joint1_z", "joint2_x", "joint3_y"],
            position=[0.1, 0.2, 0.3], velocity=[0.0] * 3, effort=[1.0] * 3,
        )
        sent[k] = time.perf_counter_ns()
        writer.write(message)
        time.sleep(0.002)
    time.sleep(0.3)
    with arrivals.lock:
        return [(arrivals.times[k] - sent[k]) / 1e3 for k in sent if k in arrivals.times]


def _sample(module_id: str, t: float) -> dict[str, Any]:
    return {
        "robot": names.DEFAULT_ROBOT, "module_id": module_id, "t": t, "reference": 0.1,
        "position": 0.1, "error": 0.0, "velocity_estimate": 0.0, "pressure_a": 2e5,
        "pressure_b": 1e5, "valve_v": 5.0, "controller": "ct", "state": "holding",
    }


async def bridged(count: int, cpu_seconds: float) -> dict[str, Any]:
    """Bridge latency (count cycles) and CPU with/without the bridge (cpu_seconds each)."""
    robot = load(example_path("cartesian_3dof"))
    platform = Platform("bench", InProcessTransport(InProcessNetwork()))
    await platform.start()
    topic_of = {m: names.telemetry_topic(names.DEFAULT_ROBOT, m) for m in MODULES}

    async def stream(seconds: float) -> float:
        """Three modules' telemetry at 100 Hz for ``seconds`` of wall time; CPU seconds."""
        cpu = time.process_time()
        begun = time.monotonic()
        k = 0
        while time.monotonic() - begun < seconds:
            for m in MODULES:
                platform.publish(topic_of[m], _sample(m, 1000.0 + k * 0.01))
            k += 1
            await asyncio.sleep(max(0.0, begun + k * 0.01 - time.monotonic()))
        return time.process_time() - cpu

    without = await stream(cpu_seconds)
    bridge = RosBridge(platform, robot, options=BridgeOptions(domain_id=DOMAIN))
    await bridge.start()  # joins the domain with the loopback configuration
    bare = bare_latency(count)  # the anchor, on the same domain, the bridge idle
    participant = DomainParticipant(DOMAIN)
    arrivals = Arrivals()
    _reader = DataReader(
        participant, Topic(participant, "rt/joint_states", dds.JointState),
        qos=dds.STREAM_QOS, listener=arrivals.listener(),
    )
    await asyncio.sleep(0.5)  # discovery
    with_bridge = await stream(cpu_seconds)
    sent: dict[int, int] = {}
    for k in range(count):
        t = 2000.0 + k * 0.01
        for m in MODULES[:-1]:
            platform.publish(topic_of[m], _sample(m, t))
        sent[round(t * 1e9)] = time.perf_counter_ns()
        platform.publish(topic_of[MODULES[-1]], _sample(MODULES[-1], t))
        await asyncio.sleep(0.005)
    await asyncio.sleep(0.3)
    published = bridge.published
    await bridge.stop()
    await platform.stop()
    with arrivals.lock:
        latencies = [(arrivals.times[k] - sent[k]) / 1e3 for k in sent if k in arrivals.times]
    return {
        "latencies": latencies,
        "received": len(latencies),
        "published": published,
        "cpu_without_s": without,
        "cpu_with_s": with_bridge,
        "bare": bare,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples (≤ 30 s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    count = 300 if args.quick else 2000
    cpu_seconds = 3.0 if args.quick else 10.0
    load_before = os.getloadavg()
    bridge = run_realtime(lambda clock: bridged(count, cpu_seconds))
    bare = bridge["bare"]
    bridge_figures = _percentiles(bridge["latencies"])
    bare_figures = _percentiles(bare)
    cpu_percent = 100 * (bridge["cpu_with_s"] - bridge["cpu_without_s"]) / cpu_seconds
    figures = {
        "bridge_latency_median_us": round(bridge_figures["median_us"], 1),
        "bridge_latency_p99_us": round(bridge_figures["p99_us"], 1),
        "bare_dds_latency_median_us": round(bare_figures["median_us"], 1),
        "bare_dds_latency_p99_us": round(bare_figures["p99_us"], 1),
        "latency_ratio_median": round(bridge_figures["median_us"] / bare_figures["median_us"], 2),
        "joint_states_received": bridge["received"],
        "cycles_sent": count,
        "bridge_cpu_percent_per_robot": round(cpu_percent, 2),
        "cpu_with_bridge_s": round(bridge["cpu_with_s"], 3),
        "cpu_without_bridge_s": round(bridge["cpu_without_s"], 3),
        "telemetry_seconds": cpu_seconds,
        "loadavg_1min": round(load_before[0], 2),
        "quick": args.quick,
    }
    if args.json:
        print(json.dumps(figures))
        return
    for name, value in figures.items():
        print(f"{name:32s} {value}")


if __name__ == "__main__":
    main()
