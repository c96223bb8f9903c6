"""Agent platform benchmark: request round trips in-process and over Zenoh, with anchors.

Figures, each measured in this run:

* in-process request→inform round trip (median, p99) and sustained requests/s (sequential
  and pipelined), against an anchor: a bare asyncio future ping-pong between two tasks;
* over Zenoh between two OS processes on 127.0.0.1: the same request round trip and
  pipelined requests/s, against the raw Zenoh anchors measured in the same processes —
  pub/sub ping-pong and get→queryable (our overhead is reported as a ratio) — and against
  an *asyncio floor*: a ping-pong over the platforms' own sessions where each side hands
  the sample to its event loop with ``call_soon_threadsafe`` and answers from there, the
  least any asyncio agent platform on Zenoh pays (the goal ≤ 1.5× raw is judged against
  get→queryable, Zenoh's own request/reply, whose 1.5× is the issue's ≈0.35 ms);
* the same Zenoh figures with each process's threads kept on a core of its own (where
  there are two): on a virtual machine, waking a thread on another core is much of a
  round trip;
* a Contract Net round with 10 participants in the other process;
* a yellow-pages search among 1,000 registered agents (direct index call and full request);
* how long a dead agent stays in the yellow pages after its process is killed or frozen
  (lease 1 s), and in simulation after its platform is cut off;
* the time to start 1,000 agents on one platform, and the cost of 1 ms tickers in
  simulation (6 agents × 1 kHz × 8 s).

    python bench/bench_agents.py [--quick] [--json]

Every loop is bounded in count and in time. ``--serve`` is the other process's role.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from typing import Any

import zenoh

from modbot.agents import (
    Agent,
    AtomicSkill,
    InProcessNetwork,
    InProcessTransport,
    Platform,
    PlatformKey,
    SimulatedClock,
    TickerBehaviour,
    WallClock,
    YellowPages,
    ZenohTransport,
    native_skill,
    run_realtime,
    run_simulated,
    zenoh_config,
)
from modbot.agents.skills import SkillSpec

KEY = PlatformKey("benchmark-platform-key-0123456789")
LOOP_LIMIT = 20.0  # s, bound of every timed loop
CONTEXT = {  # SPADE and raw figures quoted by the issue, measured on this machine type
    "spade_xmpp_median_ms": 2.7,
    "spade_sequential_req_per_s": 360,
    "spade_pipelined_req_per_s": 800,
    "spade_in_process_ms": 0.16,
    "zenoh_pubsub_median_ms": 0.17,
    "zenoh_get_queryable_median_ms": 0.24,
}


class Echo(Agent):
    @native_skill()
    def echo(self, x: Any = None) -> Any:
        return x


class Bidder(Agent):
    def __init__(self, name: str, cost: float) -> None:
        super().__init__(name)
        self.add_skill(AtomicSkill("job", self.job, bid=lambda args: {"cost": cost}))

    def job(self) -> str:
        return self.name


def percentile(samples: list[float], q: float) -> float:
    ordered = sorted(samples)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def summary(samples_s: list[float]) -> dict[str, float]:
    return {
        "median_us": round(statistics.median(samples_s) * 1e6, 2),
        "p99_us": round(percentile(samples_s, 0.99) * 1e6, 2),
        "samples": len(samples_s),
    }


async def round_trips(call: Any, count: int) -> list[float]:
    samples = []
    deadline = time.perf_counter() + LOOP_LIMIT
    for index in range(count):
        started = time.perf_counter()
        await call(index)
        samples.append(time.perf_counter() - started)
        if time.perf_counter() > deadline:
            break
    return samples


async def pipelined(call: Any, count: int, window: int) -> float:
    """Requests/s with ``window`` requests in flight at all times."""
    done = 0
    started = time.perf_counter()
    deadline = started + LOOP_LIMIT

    async def worker() -> None:
        nonlocal done
        while done < count and time.perf_counter() < deadline:
            done += 1
            await call(done)

    await asyncio.gather(*(worker() for _ in range(window)))
    return done / (time.perf_counter() - started)


# -- in-process -------------------------------------------------------------------------------
async def anchor_asyncio(count: int) -> list[float]:
    """Two tasks passing a value through futures: the floor of any asyncio round trip."""
    loop = asyncio.get_running_loop()
    inbox: asyncio.Queue[tuple[int, asyncio.Future[int]]] = asyncio.Queue()

    async def server() -> None:
        while True:
            value, answer = await inbox.get()
            answer.set_result(value)

    task = asyncio.ensure_future(server())

    async def call(index: int) -> int:
        future: asyncio.Future[int] = loop.create_future()
        inbox.put_nowait((index, future))
        return await future

    samples = await round_trips(call, count)
    task.cancel()
    return samples


async def in_process(count: int) -> dict[str, Any]:
    platform = Platform("bench")
    await platform.start()
    await platform.add_agent(Echo("echo"))
    user = await platform.add_agent(Agent("user"))

    async def call(index: int) -> Any:
        return await user.request("echo", "echo", {"x": index})

    await round_trips(call, 1000)  # warm-up
    samples = await round_trips(call, count)
    anchor = await anchor_asyncio(count)
    sequential = len(samples) / sum(samples)
    piped = await pipelined(call, count, 64)
    await platform.stop()
    ours = summary(samples)
    base = summary(anchor)
    return {
        "request": ours,
        "anchor_asyncio": base,
        "ratio_to_anchor": round(ours["median_us"] / base["median_us"], 2),
        "sequential_req_per_s": round(sequential),
        "pipelined_req_per_s": round(piped),
    }


# -- the other process -----------------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def serve(port: int, participants: int) -> None:
    """The responder process: raw Zenoh echoes plus a platform with echo and bidders."""

    async def main(clock: WallClock) -> None:
        transport = ZenohTransport(key=KEY, listen=[f"tcp/127.0.0.1:{port}"])
        platform = Platform("server", transport)
        await platform.start()
        session = transport.session
        assert session is not None
        pong = session.declare_publisher("bench/pong", express=True)
        session.declare_subscriber("bench/ping", lambda s: pong.put(s.payload))
        session.declare_queryable("bench/query", lambda q: q.reply("bench/query", q.payload or b""))
        loop = asyncio.get_running_loop()
        floor_pong = session.declare_publisher("bench/floor/pong", express=True)
        session.declare_subscriber(
            "bench/floor/ping",
            lambda s: loop.call_soon_threadsafe(floor_pong.put, s.payload.to_bytes()),
        )
        await platform.add_agent(Echo("echo@server"))
        for index in range(participants):
            await platform.add_agent(Bidder(f"bidder{index}@server", float(index)))
        print("READY", flush=True)
        await asyncio.to_thread(sys.stdin.read)
        await platform.stop()

    run_realtime(main)


def start_server(port: int, participants: int = 10) -> subprocess.Popen[str]:
    process = subprocess.Popen(
        [sys.executable, __file__, "--serve", str(port), str(participants)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert process.stdout is not None
    line = process.stdout.readline()
    if line.strip() != "READY":
        raise RuntimeError(f"benchmark server did not start: {line!r}")
    return process


class RawZenoh:
    """Raw Zenoh round trips from a plain session (no asyncio, no agents): the anchors."""

    def __init__(self, port: int) -> None:
        self.session = zenoh.open(zenoh_config(connect=[f"tcp/127.0.0.1:{port}"]))
        self.arrived = threading.Event()
        self.subscriber = self.session.declare_subscriber(
            "bench/pong", lambda s: self.arrived.set()
        )
        self.ping = self.session.declare_publisher("bench/ping", express=True)
        self.querier = self.session.declare_querier("bench/query", timeout=1.0)

    def pubsub(self, count: int) -> list[float]:
        samples = []
        for _ in range(count):
            self.arrived.clear()
            started = time.perf_counter()
            self.ping.put(b"x")
            if self.arrived.wait(1.0):
                samples.append(time.perf_counter() - started)
        return samples

    def get(self, count: int) -> list[float]:
        samples = []
        for _ in range(count):
            started = time.perf_counter()
            replies = list(self.querier.get(payload=b"x"))
            if replies and replies[0].ok is not None:
                samples.append(time.perf_counter() - started)
        return samples

    def close(self) -> None:
        self.session.close()


class AsyncioFloor:
    """Ping-pong between two event loops over Zenoh, one loop hop per side: no agents."""

    def __init__(self, session: zenoh.Session) -> None:
        self.loop = asyncio.get_running_loop()
        self.waiting: asyncio.Future[None] | None = None
        self.subscriber = session.declare_subscriber(
            "bench/floor/pong", lambda s: self.loop.call_soon_threadsafe(self._arrived)
        )
        self.ping = session.declare_publisher("bench/floor/ping", express=True)

    def _arrived(self) -> None:
        if self.waiting is not None and not self.waiting.done():
            self.waiting.set_result(None)

    async def round_trip(self, index: int) -> None:
        self.waiting = self.loop.create_future()
        self.ping.put(b"x")
        await asyncio.wait_for(self.waiting, 1.0)


async def over_zenoh(port: int, count: int, rounds: int) -> dict[str, Any]:
    """Agents' round trips interleaved block by block with the raw anchors (same load)."""
    transport = ZenohTransport(key=KEY, listen=[], connect=[f"tcp/127.0.0.1:{port}"])
    platform = Platform("client", transport)
    await platform.start()
    raw = RawZenoh(port)
    try:
        user = await platform.add_agent(Agent("user@client"))
        for _ in range(200):
            if "echo@server" in transport.remote_agents:
                break
            await asyncio.sleep(0.01)

        async def call(index: int) -> Any:
            return await user.request("echo@server", "echo", {"x": index})

        assert transport.session is not None
        floor = AsyncioFloor(transport.session)
        await round_trips(call, 300)
        await round_trips(floor.round_trip, 300)
        raw.pubsub(300)
        raw.get(100)
        ours: list[float] = []
        floored: list[float] = []
        pubsub: list[float] = []
        got: list[float] = []
        block = 250
        deadline = time.perf_counter() + 3 * LOOP_LIMIT
        while len(ours) < count and time.perf_counter() < deadline:
            ours += await round_trips(call, block)
            floored += await round_trips(floor.round_trip, block // 2)
            pubsub += raw.pubsub(block)
            got += raw.get(block // 2)
        sequential = len(ours) / sum(ours)
        await pipelined(call, 1000, 128)  # warm-up: Zenoh's batches and queues settle
        piped = await pipelined(call, count, 128)
        participants = [f"bidder{i}@server" for i in range(10)]
        cnp_deadline = 0.5
        cnp = []
        limit = time.perf_counter() + LOOP_LIMIT
        for _ in range(rounds):
            started = time.perf_counter()
            result = await user.contract_net(
                "job", participants=participants, deadline=cnp_deadline
            )
            cnp.append(time.perf_counter() - started)
            assert result.winner.name == "bidder0@server" and len(result.proposals) == 10
            if time.perf_counter() > limit:
                break
        return {
            "raw": {"pubsub": summary(pubsub), "get_queryable": summary(got)},
            "asyncio_floor": summary(floored),
            "agents": {
                "request": summary(ours),
                "sequential_req_per_s": round(sequential),
                "pipelined_req_per_s": round(piped),
                "contract_net_10": {**summary(cnp), "deadline_s": cnp_deadline},
            },
        }
    finally:
        raw.close()
        await platform.stop()


def pin_process(pid: int, cpus: set[int]) -> None:
    """Keep every thread of process ``pid`` on ``cpus`` (threads it starts later inherit it)."""
    for task in os.listdir(f"/proc/{pid}/task"):
        with contextlib.suppress(ProcessLookupError):  # a thread that just ended
            os.sched_setaffinity(int(task), cpus)


def zenoh_section(count: int, rounds: int, *, pinned: bool = False) -> dict[str, Any]:
    """The Zenoh figures; ``pinned`` keeps each process's threads on a core of its own."""
    port = free_port()
    server = start_server(port)
    everywhere = os.sched_getaffinity(0)
    if pinned:
        first, second = sorted(everywhere)[:2]
        pin_process(server.pid, {second})
        pin_process(os.getpid(), {first})
    try:
        measured = run_realtime(lambda clock: over_zenoh(port, count, rounds))
    finally:
        if pinned:
            pin_process(os.getpid(), everywhere)
        assert server.stdin is not None
        server.stdin.close()
        server.wait(10)
    ours = measured["agents"]["request"]["median_us"]
    return {
        **measured,
        "ratio_to_raw_pubsub": round(ours / measured["raw"]["pubsub"]["median_us"], 2),
        "ratio_to_raw_get": round(ours / measured["raw"]["get_queryable"]["median_us"], 2),
        "ratio_to_asyncio_floor": round(ours / measured["asyncio_floor"]["median_us"], 2),
        "floor_ratio_to_raw_get": round(
            measured["asyncio_floor"]["median_us"] / measured["raw"]["get_queryable"]["median_us"],
            2,
        ),
    }


# -- yellow pages -------------------------------------------------------------------------------
async def yellow_pages_search(agents: int, count: int) -> dict[str, Any]:
    platform = Platform("yp-bench")
    await platform.start()
    directory = await platform.add_agent(YellowPages("yp", area="line", max_lease=3600))
    assert isinstance(directory, YellowPages)
    user = await platform.add_agent(Agent("user"))
    pages = user.yellow_pages("yp")
    for index in range(agents):
        spec = SkillSpec("move", parameters={"stroke_mm": 100 + index % 400, "kind": "linear"})
        other = SkillSpec(f"skill{index % 50}")
        await user.request(
            "yp",
            "register",
            {
                "registration": {
                    "agent": f"m{index}",
                    "skills": [spec.to_json(), other.to_json()],
                    "areas": [f"line/robot{index % 20}"],
                    "lease": 3600,
                }
            },
        )
    where = {"stroke_mm": {">=": 490}}

    def search() -> int:
        return len(directory.find("skill7", None, "line/robot7"))

    direct = []
    for _ in range(count):
        started = time.perf_counter()
        search()
        direct.append(time.perf_counter() - started)
    constrained = []
    for _ in range(count):
        started = time.perf_counter()
        directory.find("move", where)
        constrained.append(time.perf_counter() - started)

    async def request(index: int) -> Any:
        return await pages.search("skill7", area="line/robot7")

    via_request = await round_trips(request, count)
    found = len(await pages.search("skill7", area="line/robot7"))
    await platform.stop()
    return {
        "registered": agents,
        "matches": found,
        "find_skill_in_area": summary(direct),
        "find_with_parameter_constraint_over_all": summary(constrained),
        "search_request_round_trip": summary(via_request),
    }


# -- leases ---------------------------------------------------------------------------------------
def lease_simulated(lease: float) -> dict[str, float]:
    async def main(clock: SimulatedClock) -> float:
        network = InProcessNetwork()
        pc = Platform("pc", InProcessTransport(network))
        module = Platform("module", InProcessTransport(network))
        await pc.start()
        await module.start()
        await pc.add_agent(YellowPages("yp@pc", area="robot"))
        leader = await pc.add_agent(Agent("leader@pc"))
        joint = await module.add_agent(Echo("m1@module"))
        await joint.yellow_pages("yp@pc").register(lease=lease)
        notices = await leader.yellow_pages("yp@pc").subscribe()
        await notices.get(timeout=1)
        await clock.sleep(lease * 2.345)  # an arbitrary phase of the renewal cycle
        cut = clock.now()
        network.isolate(module)
        await notices.get(timeout=lease * 3)
        return clock.now() - cut

    return {"lease_s": lease, "left_after_s": round(run_simulated(main), 4)}


async def lease_over_zenoh(how: signal.Signals, lease: float) -> float:
    port = free_port()
    platform = Platform("home", ZenohTransport(key=KEY, listen=[f"tcp/127.0.0.1:{port}"]))
    await platform.start()
    process = None
    try:
        await platform.add_agent(YellowPages("yp@home", area="line"))
        leader = await platform.add_agent(Agent("leader@home"))
        notices = await leader.yellow_pages("yp@home").subscribe()
        process = subprocess.Popen(
            [sys.executable, __file__, "--module", str(port), str(lease)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        joined = await notices.get(timeout=20)
        assert joined is not None and joined["event"] == "join"
        await asyncio.sleep(lease * 1.3)
        started = time.monotonic()
        os.kill(process.pid, how)
        left = await notices.get(timeout=lease * 5)
        assert left is not None and left["event"] == "leave"
        return time.monotonic() - started
    finally:
        if process is not None:
            process.kill()
            process.wait()
        await platform.stop()


def module(port: int, lease: float) -> None:
    async def main(clock: WallClock) -> None:
        transport = ZenohTransport(key=KEY, listen=[], connect=[f"tcp/127.0.0.1:{port}"])
        platform = Platform("module", transport)
        await platform.start()
        agent = await platform.add_agent(Echo("m1@module"))
        for _ in range(100):
            if "yp@home" in transport.remote_agents:
                break
            await asyncio.sleep(0.02)
        await agent.yellow_pages("yp@home").register(lease=lease)
        await asyncio.to_thread(sys.stdin.read)

    run_realtime(main)


# -- start-up and tickers -------------------------------------------------------------------------
async def start_agents(count: int) -> dict[str, float]:
    platform = Platform("many")
    await platform.start()
    started = time.perf_counter()
    for index in range(count):
        await platform.add_agent(Echo(f"a{index}"))
    elapsed = time.perf_counter() - started
    await platform.stop()
    return {"agents": count, "start_s": round(elapsed, 4)}


class Tick(TickerBehaviour):
    async def on_tick(self) -> None:
        pass


def tickers(modules: int, seconds: float) -> dict[str, float]:
    async def main(clock: SimulatedClock) -> int:
        platform = Platform("sim")
        await platform.start()
        behaviours = [Tick(0.001) for _ in range(modules)]
        for index, behaviour in enumerate(behaviours):
            agent = await platform.add_agent(Agent(f"module{index}"))
            agent.add_behaviour(behaviour)
        await clock.sleep(seconds + 1e-9)
        await platform.stop()
        return sum(b.ticks for b in behaviours)

    started = time.process_time()
    ticks = run_simulated(main)
    cpu = time.process_time() - started
    return {
        "modules": modules,
        "simulated_s": seconds,
        "ticks": ticks,
        "cpu_s": round(cpu, 3),
        "ticks_per_cpu_s": round(ticks / cpu),
        "faster_than_real_time": round(seconds / cpu, 1),
    }


# -- main ---------------------------------------------------------------------------------------
def goals(report: dict[str, Any]) -> dict[str, bool]:
    zen = report["zenoh"]
    lease = report["leases"]
    cnp = zen["agents"]["contract_net_10"]
    return {
        "in_process_median_le_20us": report["in_process"]["request"]["median_us"] <= 20,
        "in_process_ge_50k_req_per_s": max(
            report["in_process"]["sequential_req_per_s"],
            report["in_process"]["pipelined_req_per_s"],
        )
        >= 50_000,
        "zenoh_le_1_5x_raw_get_queryable": zen["ratio_to_raw_get"] <= 1.5,
        "zenoh_ge_10k_pipelined_req_per_s": zen["agents"]["pipelined_req_per_s"] >= 10_000,
        "contract_net_le_2ms_plus_deadline": cnp["median_us"] / 1e3 <= 2 + cnp["deadline_s"] * 1e3,
        "yp_search_1000_le_100us": report["yellow_pages"]["find_skill_in_area"]["median_us"] <= 100,
        "dead_agent_leaves_within_lease_plus_100ms": max(
            lease["killed_s"], lease["frozen_s"], lease["simulated"]["left_after_s"]
        )
        <= lease["lease_s"] + 0.1,
        "1000_agents_start_le_2s": report["start"]["start_s"] <= 2,
    }


def run(quick: bool) -> dict[str, Any]:
    count = 3000 if quick else 20_000
    zenoh_count = 2000 if quick else 10_000
    rounds = 20 if quick else 200
    lease = 1.0
    report: dict[str, Any] = {"quick": quick, "load_average_at_start": os.getloadavg()[0]}
    report["in_process"] = run_realtime(lambda clock: in_process(count))
    report["zenoh"] = zenoh_section(zenoh_count, rounds)
    if len(os.sched_getaffinity(0)) >= 2:
        report["zenoh_pinned"] = zenoh_section(zenoh_count // 2, rounds // 2, pinned=True)
    report["yellow_pages"] = run_realtime(
        lambda clock: yellow_pages_search(1000, 1000 if quick else 5000)
    )
    report["leases"] = {
        "lease_s": lease,
        "simulated": lease_simulated(lease),
        "killed_s": round(run_realtime(lambda clock: lease_over_zenoh(signal.SIGKILL, lease)), 4),
        "frozen_s": round(run_realtime(lambda clock: lease_over_zenoh(signal.SIGSTOP, lease)), 4),
    }
    report["start"] = run_realtime(lambda clock: start_agents(1000))
    report["tickers"] = tickers(6, 2.0 if quick else 8.0)
    report["context"] = CONTEXT
    report["load_average_at_end"] = os.getloadavg()[0]
    report["goals_met"] = goals(report)
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples (≤ 30 s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--serve", nargs=2, type=int, help=argparse.SUPPRESS)
    parser.add_argument("--module", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    zenoh.init_log_from_env_or("error")
    if args.serve:
        serve(*args.serve)
        return
    if args.module:
        module(int(args.module[0]), float(args.module[1]))
        return
    started = time.perf_counter()
    report = run(args.quick)
    report["bench_s"] = round(time.perf_counter() - started, 1)
    if args.json:
        print(json.dumps(report))
    else:
        print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
