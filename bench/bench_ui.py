"""Dashboard benchmark: telemetry delivered to a real browser, and what serving it costs.

Three OS processes on 127.0.0.1, as in a distributed run: a telemetry source publishes a
3-joint TelemetrySample stream at 50 Hz per joint over Zenoh (absolute deadlines, plus a
RobotStatus every second); ``modbot serve --connect`` attaches the dashboard to it; Debian's
headless Chromium opens the page. Over the measuring window:

* updates/s reaching the browser: telemetry samples per joint per second (the slowest
  joint) and WebSocket telemetry frames per second, against the anchor — the rate the
  source actually published, measured by the source itself — as a ratio;
* the server's CPU: user + system time of the ``modbot serve`` process (all its threads,
  from /proc/<pid>/stat) over the window, as % of one core, against the anchor — a bare
  platform subscribing to the same stream over Zenoh and doing nothing else, measured
  right after for as long — as a ratio (what the dashboard costs on top of receiving).

    python bench/bench_ui.py [--quick] [--json]

Every loop is bounded in count and time. ``--source`` is the telemetry source's role.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

KEY = "benchmark-dashboard-key-0123456789"
JOINTS = ("z", "x", "y")
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--enable-unsafe-swiftshader",
]
START_LIMIT = 60.0  # s, bound of every wait for a process or the page


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


# -- the telemetry source (its own process) -------------------------------------------------
async def _source(endpoint: str, rate_hz: float, seconds: float) -> None:
    from modbot.agents import Platform, PlatformKey, ZenohTransport
    from modbot.mechatronic import names
    from modbot.mechatronic.telemetry import ModuleEntry, RobotStatus, TelemetrySample

    platform = Platform(
        "source", ZenohTransport(key=PlatformKey(KEY), listen=[endpoint], connect=[])
    )
    await platform.start()
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    loop.add_signal_handler(signal.SIGINT, stop.set)
    topics = {j: names.telemetry_topic(names.DEFAULT_ROBOT, j) for j in JOINTS}
    status_topic = names.robot_status_topic(names.DEFAULT_ROBOT)
    period = 1.0 / rate_hz
    published = 0
    begun = loop.time()
    print("source ready", flush=True)
    tick = 0
    while not stop.is_set() and loop.time() - begun < seconds:
        now = platform.clock.now()
        for index, joint in enumerate(JOINTS):
            reference = 0.15 + 0.1 * ((tick % 400) / 400)
            position = reference + 0.0005 * (index + 1)
            platform.publish(topics[joint], TelemetrySample(
                robot=names.DEFAULT_ROBOT, module_id=joint, t=now, reference=reference,
                position=position, error=position - reference, velocity_estimate=0.0,
                pressure_a=3.1e5, pressure_b=2.9e5, valve_v=5.2, controller="ct",
                state="following",
            ).to_json())
        published += 1
        if tick % int(rate_hz) == 0:
            platform.publish(status_topic, RobotStatus(
                robot=names.DEFAULT_ROBOT, state="moving", modules=[
                    ModuleEntry(id=j, type="linear-dgpil-32-300", joint=k, state="active",
                                host="source", agents=[]) for k, j in enumerate(JOINTS)
                ], time=now,
            ).to_json())
        tick += 1
        deadline = begun + tick * period
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), max(0.0, deadline - loop.time()))
    elapsed = loop.time() - begun
    print(json.dumps({"published_per_joint": published, "seconds": elapsed}), flush=True)
    await platform.stop()


# -- the anchor: a bare subscriber (its own process) ----------------------------------------
async def _subscriber(endpoint: str, seconds: float) -> None:
    from modbot.agents import Platform, PlatformKey, ZenohTransport
    from modbot.mechatronic import names

    platform = Platform(
        "anchor", ZenohTransport(key=PlatformKey(KEY), listen=[], connect=[endpoint])
    )
    await platform.start()
    subscription = platform.subscribe(names.telemetry_topic(names.DEFAULT_ROBOT), maxsize=4096)
    received = 0

    async def pump() -> None:
        nonlocal received
        while (sample := await subscription.get()) is not None:
            received += 1 + len(subscription.take_all())
            del sample

    task = asyncio.get_running_loop().create_task(pump())
    await asyncio.sleep(1.0)  # past the start-up transient, as for the server
    cpu, wall, counted = time.process_time(), time.monotonic(), received
    await asyncio.sleep(seconds)
    cpu_percent = 100 * (time.process_time() - cpu) / (time.monotonic() - wall)
    rate = (received - counted) / (time.monotonic() - wall) / len(JOINTS)
    task.cancel()
    await platform.stop()
    print(json.dumps({"cpu_percent": cpu_percent, "hz_per_joint": rate}), flush=True)


# -- the measurement -----------------------------------------------------------------------
class Process:
    """A child process whose stdout lines we read without blocking."""

    def __init__(self, command: list[str], env: dict[str, str]) -> None:
        self.popen = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      text=True, env=env)
        assert self.popen.stdout is not None
        self._stdout = self.popen.stdout
        self.lines: list[str] = []
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._stdout, selectors.EVENT_READ)

    def wait_for(self, text: str, limit: float = START_LIMIT) -> str:
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            for line in self.lines:
                if text in line:
                    return line
            if self.popen.poll() is not None:
                break
            if self._selector.select(0.1):
                self.lines.append(self._stdout.readline())
        raise RuntimeError(f"{self.popen.args!r}: no {text!r} in {''.join(self.lines)!r}")

    def stop(self) -> str:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(15)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        rest = self._stdout.read()
        self._selector.close()
        return "".join(self.lines) + rest


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of ``pid`` (all threads) from /proc/<pid>/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _browser_counts(page: Any) -> dict[str, Any]:
    return page.evaluate(
        "({now: performance.now(), samples: {...window.__modbot.stats.samples},"
        " frames: window.__modbot.stats.telemetryFrames})"
    )


def measure(window_s: float) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    env = {**os.environ, "MODBOT_PLATFORM_KEY": KEY}
    zenoh_port, http_port = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    source = Process([sys.executable, __file__, "--source", "--listen", endpoint,
                      "--seconds", str(2 * window_s + 2 * START_LIMIT)], env)
    server: Process | None = None
    try:
        source.wait_for("source ready")
        server = Process([sys.executable, "-m", "modbot", "serve", "--connect", endpoint,
                          "--port", str(http_port)], env)
        url = server.wait_for("dashboard of").split(" on ")[1].split()[0]
        with sync_playwright() as playwright, tempfile.TemporaryDirectory() as profile:
            context = playwright.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, args=CHROMIUM_ARGS,
                viewport={"width": 1600, "height": 1000},
            )
            page = context.new_page()
            page.goto(url)
            page.wait_for_function(
                f"Object.keys(window.__modbot.stats.samples).length === {len(JOINTS)}",
                timeout=START_LIMIT * 1000,
            )
            page.wait_for_timeout(1000)  # past the start-up transient
            before, cpu_before, wall_before = _browser_counts(page), cpu_seconds(
                server.popen.pid), time.monotonic()
            page.wait_for_timeout(window_s * 1000)
            after, cpu_after, wall_after = _browser_counts(page), cpu_seconds(
                server.popen.pid), time.monotonic()
            context.close()
        server.stop()
        server = None
        anchor_process = Process([sys.executable, __file__, "--subscriber", "--listen", endpoint,
                                  "--seconds", str(window_s)], env)
        anchor = json.loads(anchor_process.wait_for("cpu_percent", window_s + START_LIMIT))
        anchor_process.stop()
    finally:
        if server is not None:
            server.stop()
        report = source.stop()
    published = json.loads(next(line for line in report.splitlines()
                                if "published_per_joint" in line))
    source_hz = published["published_per_joint"] / published["seconds"]
    browser_s = (after["now"] - before["now"]) / 1000
    per_joint = {j: (after["samples"][j] - before["samples"][j]) / browser_s for j in JOINTS}
    frames_hz = (after["frames"] - before["frames"]) / browser_s
    cpu_percent = 100 * (cpu_after - cpu_before) / (wall_after - wall_before)
    slowest = min(per_joint.values())
    return {
        "window_s": round(browser_s, 2),
        "source_hz_per_joint": round(source_hz, 2),
        "browser_samples_hz_per_joint": {j: round(v, 2) for j, v in per_joint.items()},
        "browser_updates_hz": round(slowest, 2),
        "browser_frames_hz": round(frames_hz, 2),
        "delivered_ratio": round(slowest / source_hz, 3),
        "server_cpu_percent_of_one_core": round(cpu_percent, 2),
        "anchor_subscriber_cpu_percent": round(anchor["cpu_percent"], 2),
        "anchor_subscriber_hz_per_joint": round(anchor["hz_per_joint"], 2),
        "server_cpu_ratio_to_anchor": round(cpu_percent / max(anchor["cpu_percent"], 1e-9), 2),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="5 s window instead of 30 s")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--source", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--subscriber", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--listen", help=argparse.SUPPRESS)
    parser.add_argument("--rate", type=float, default=50.0, help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=120.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.source:
        asyncio.run(_source(args.listen, args.rate, args.seconds))
        return 0
    if args.subscriber:
        asyncio.run(_subscriber(args.listen, args.seconds))
        return 0
    figures = measure(5.0 if args.quick else 30.0)
    if args.json:
        print(json.dumps(figures))
    else:
        print(
            f"telemetry at {figures['source_hz_per_joint']} Hz per joint (3 joints) reached the "
            f"browser at {figures['browser_updates_hz']} updates/s per joint "
            f"({figures['browser_frames_hz']} frames/s), ratio {figures['delivered_ratio']}; "
            f"server CPU {figures['server_cpu_percent_of_one_core']} % of one core over "
            f"{figures['window_s']} s, {figures['server_cpu_ratio_to_anchor']}x a bare "
            f"subscriber of the stream ({figures['anchor_subscriber_cpu_percent']} %)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
