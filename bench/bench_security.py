"""Wire security benchmark: what freshness and encryption cost per message, against signing.

Each figure is one message sealed by the sender and opened by a receiver, in this process
(no network: the network's share is the same for every mode), measured in the same run:

* **anchor** — the wire as it was before freshness: HMAC-SHA256 over key expression and
  payload, verified on receipt (`PlatformKey.sign` / `verify`), nothing else;
* **signed + fresh** — the default now (`Sealer` / `Opener`, `encrypt=False`): the 33-byte
  header (session, counter, timestamp) under the HMAC, then the replay check;
* **sealed** — ``encrypt=True``: ChaCha20-Poly1305 of the payload with the header as
  associated data, then the replay check;
* **replay check alone** — `ReplayGuard.check` per message.

For three payloads: a 120-byte valve command, a 600-byte ACL request and a 16 KiB
trajectory. Medians over repeated batches; ratios are to the anchor of the same payload.

    python bench/bench_security.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

from modbot.agents import PlatformKey
from modbot.agents.envelope import Opener, Sealer
from modbot.agents.freshness import ReplayGuard

KEY = PlatformKey("bench-security-key-0123456789")
KEY_EXPR = "modbot/topic/world/robot1/z/valve"
PAYLOADS = {
    "valve_120B": b'{"volts": 5.0123, "t": 1234.5678, "seq": 42}'.ljust(120, b" "),
    "acl_600B": b'{"acl": 1, "performative": "request", "content": {}}'.ljust(600, b" "),
    "trajectory_16KiB": b"[" + b"0.123456789," * 1365 + b"0]",
}


def _per_message_us(run_batch: Callable[[int], None], batch: int, repeats: int) -> float:
    """Median over ``repeats`` batches of the time per message, µs."""
    samples = []
    for _ in range(repeats):
        begun = time.perf_counter()
        run_batch(batch)
        samples.append((time.perf_counter() - begun) / batch * 1e6)
    return statistics.median(samples)


def _anchor(payload: bytes) -> Callable[[int], None]:
    signed = KEY_EXPR.encode() + b"\0"

    def run(count: int) -> None:
        for _ in range(count):
            tag = KEY.sign(signed + payload)
            if not KEY.verify(signed + payload, tag):
                raise AssertionError("anchor: a tag did not verify")

    return run


def _sealed(payload: bytes, encrypt: bool) -> Callable[[int], None]:
    sealer = Sealer(KEY, encrypt=encrypt)
    opener = Opener(KEY, encrypt=encrypt, guard=ReplayGuard())

    def run(count: int) -> None:
        for _ in range(count):
            wire, attachment = sealer.seal(KEY_EXPR, payload)
            if opener.open(KEY_EXPR, wire, attachment) != payload:
                raise AssertionError("a sealed message did not open")

    return run


def _guard_only() -> Callable[[int], None]:
    guard = ReplayGuard()
    session = os.urandom(16)
    counter = 0

    def run(count: int) -> None:
        nonlocal counter
        for _ in range(count):
            counter += 1
            if guard.check(session, counter, time.time()) is not None:  # stamped as sent
                raise AssertionError("a fresh counter was refused")

    return run


def measure(quick: bool) -> dict[str, Any]:
    batch, repeats = (2000, 5) if quick else (5000, 9)
    report: dict[str, Any] = {"quick": quick, "load_average_at_start": os.getloadavg()[0]}
    report["replay_check_us"] = round(_per_message_us(_guard_only(), batch, repeats), 3)
    for name, payload in PAYLOADS.items():
        anchor = _per_message_us(_anchor(payload), batch, repeats)
        fresh = _per_message_us(_sealed(payload, False), batch, repeats)
        sealed = _per_message_us(_sealed(payload, True), batch, repeats)
        report[f"{name}_anchor_sign_verify_us"] = round(anchor, 3)
        report[f"{name}_signed_fresh_us"] = round(fresh, 3)
        report[f"{name}_sealed_us"] = round(sealed, 3)
        report[f"{name}_signed_fresh_ratio"] = round(fresh / anchor, 2)
        report[f"{name}_sealed_ratio"] = round(sealed / anchor, 2)
    report["load_average_at_end"] = os.getloadavg()[0]
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples (≤ 30 s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    report = measure(args.quick)
    if args.json:
        print(json.dumps(report))
        return
    print(f"load average {report['load_average_at_start']:.1f} → "
          f"{report['load_average_at_end']:.1f}; one seal + open per message, median")
    print(f"replay check alone: {report['replay_check_us']:.2f} µs")
    for name in PAYLOADS:
        anchor = report[f"{name}_anchor_sign_verify_us"]
        print(
            f"{name:>17}: sign+verify {anchor:6.2f} µs | signed+fresh "
            f"{report[f'{name}_signed_fresh_us']:6.2f} µs "
            f"({report[f'{name}_signed_fresh_ratio']:.2f}×) | sealed "
            f"{report[f'{name}_sealed_us']:6.2f} µs ({report[f'{name}_sealed_ratio']:.2f}×)"
        )


if __name__ == "__main__":
    main()
