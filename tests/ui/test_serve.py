"""`modbot serve` attached over Zenoh to a robot running in another process.

The robot here is the case study on a Zenoh platform in this process (a thread of its own);
the dashboard is `modbot serve --connect`, as a user starts it next to a running robot. It
must recognise the robot from the modules' registrations by itself, flag key points with
that model, reach the modules' controllers and see the conversations on the network.
"""

from __future__ import annotations

import asyncio
import json
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from typing import Any

import pytest

from modbot.agents import Platform, PlatformKey, WallClock, ZenohTransport
from modbot.agents.yellow_pages import YellowPages
from modbot.cli import build_parser
from modbot.mechatronic import names
from modbot.mechatronic.cell import SimulatedCell
from modbot.mechatronic.launch import CellHandle, start_cell
from modbot.model import load_assembly
from modbot.model.examples import example_path
from modbot.motion.keypoints import TABLE_5_1_POINTS, TABLE_5_1_TIMES

from .browser import free_port, modbot_process

KEY = "serve-test-key-0123456789abcdef"


def test_serve_binds_loopback_by_default() -> None:
    args = build_parser().parse_args(["serve"])
    assert args.host == "127.0.0.1" and args.connect is None and args.robot == "robot1"


@pytest.fixture(scope="module")
def endpoint() -> Iterator[str]:
    """The case-study robot on a Zenoh platform listening on a free loopback port."""
    address = f"tcp/127.0.0.1:{free_port()}"
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    held: dict[str, Any] = {}

    async def start() -> None:
        clock = WallClock()
        platform = Platform("pc", ZenohTransport(key=PlatformKey(KEY), listen=[address]), clock)
        await platform.start()
        await platform.add_agent(YellowPages(names.YELLOW_PAGES, area=names.DEFAULT_LINE))
        cell = SimulatedCell(load_assembly(example_path("cartesian_3dof")))
        handle: CellHandle = await start_cell(cell, clock, platform=platform)
        await handle.wait_ready(20)
        held.update(platform=platform, handle=handle)

    async def stop() -> None:
        await held["handle"].stop()
        await held["platform"].stop()

    asyncio.run_coroutine_threadsafe(start(), loop).result(60)
    try:
        yield address
    finally:
        asyncio.run_coroutine_threadsafe(stop(), loop).result(30)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(10)


TOKEN = "serve-test-token-0123456789"


def call(url: str, path: str, body: Any = None) -> tuple[int, Any]:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(url.rstrip("/") + path, data=data,
                                     headers={"Content-Type": "application/json",
                                              "Authorization": f"token {TOKEN}"})
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status, json.load(response)
    except urllib.error.HTTPError as error:
        return error.code, json.load(error)


def test_serve_over_zenoh_recognises_checks_and_tunes(endpoint: str) -> None:
    port = free_port()
    arguments = ["serve", "--connect", endpoint, "--port", str(port), "--token", TOKEN]
    with modbot_process(arguments, "dashboard of", env={"MODBOT_PLATFORM_KEY": KEY}):
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 20
        snapshot: dict[str, Any] = {}
        while time.monotonic() < deadline:
            snapshot = call(url, "/api/snapshot")[1]
            if names.DEFAULT_ROBOT in snapshot["models"]:
                break
            time.sleep(0.2)
        else:
            pytest.fail(f"no model derived within 20 s: {snapshot.get('model_problem')}")
        model = snapshot["models"][names.DEFAULT_ROBOT]
        assert model["geometry"] == "cartesian" and [j["module"] for j in model["joints"]] == [
            "z", "x", "y"
        ]
        agents = {a["name"] for a in snapshot["agents"] if a["state"] == "registered"}
        assert {names.resource_agent_name(m) for m in "zxy"} <= agents
        assert snapshot["bench"] is None  # no simulated cell to pull modules from

        status, verdict = call(url, "/api/task/check", {
            "points": [list(p) for p in TABLE_5_1_POINTS], "times": list(TABLE_5_1_TIMES)})
        assert status == 200
        assert [p["inside"] for p in verdict["points"]] == [True, True, True, True, False]

        status, answer = call(url, "/api/modules/x/control")
        assert status == 200 and answer["status"]["module_id"] == "x"
        gains = answer["status"]["gains"]
        name = "kd" if "kd" in gains else sorted(gains)[0]
        status, _ = call(url, "/api/modules/x/gains", {"gains": {name: gains[name] + 1.0}})
        assert status == 200
        after = call(url, "/api/modules/x/control")[1]["status"]["gains"]
        assert after[name] == pytest.approx(gains[name] + 1.0)

        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and "pc" not in call(url, "/api/snapshot")[1][
                "platforms"]:
            time.sleep(0.2)
        platforms = call(url, "/api/snapshot")[1]["platforms"]
        assert {names.YELLOW_PAGES, names.leader_agent_name()} <= {
            a["name"] for a in platforms["pc"]["agents"]
        }  # found through its liveliness token, though it registered no host

        records = call(url, "/api/messages", None)[1]["records"]
        subjects = {r["subject"] for r in records}
        assert {"status", "set_gains"} <= subjects  # seen on the wire by the sniffer


def test_a_taken_port_is_one_line_naming_it() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        run = subprocess.run(
            [sys.executable, "-m", "modbot", "serve", "--port", str(port), "--connect",
             "tcp/127.0.0.1:9"],
            env={**os.environ, "MODBOT_PLATFORM_KEY": KEY}, capture_output=True, text=True,
            timeout=60, check=False,
        )
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and f"cannot listen on 127.0.0.1:{port}" in lines[0]
