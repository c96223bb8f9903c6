"""`modbot demo --ui --record`: the real-time robot records to MCAP while it runs.

Real time on a loaded machine: only what holds at any load is asserted — the file reads
back, every joint is in it, the stamps are wall-clock epoch seconds in order per joint, the
URDF is there once.
"""

from __future__ import annotations

import asyncio
import itertools
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from modbot.runtime.network import free_local_port
from modbot.ui.live import run_live_demo


def test_the_live_demo_records_an_mcap_with_wall_clock_stamps(tmp_path: Path) -> None:
    path = tmp_path / "live.mcap"
    begun = time.time()

    async def main() -> None:
        stop = asyncio.Event()
        ready = asyncio.Event()
        loop = asyncio.get_running_loop()
        run = loop.create_task(run_live_demo(
            port=free_local_port(), stop=stop, recordings=((path, "mcap"),),
            on_ready=lambda url: ready.set(),
        ))
        await asyncio.wait_for(ready.wait(), timeout=60)
        await asyncio.sleep(1.5)
        stop.set()
        await asyncio.wait_for(run, timeout=60)

    asyncio.run(main())
    stamps: dict[str, list[int]] = {}
    descriptions = 0
    with path.open("rb") as file:
        reader = make_reader(file, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic == "/robot_description":
                descriptions += 1
            elif channel.topic == "/joint_states":
                stamps.setdefault(decoded.name[0], []).append(message.log_time)
    assert descriptions == 1
    assert sorted(stamps) == ["joint1_z", "joint2_x", "joint3_y"]
    for joint in stamps.values():
        assert len(joint) > 10
        assert all(b > a for a, b in itertools.pairwise(joint))
        assert begun * 1e9 < joint[0] and joint[-1] < time.time() * 1e9
