"""A web page cannot drive the dashboard, and no request makes it fail (issue 12, "Dashboard").

Against the real app and a real-time case-study robot (as `modbot demo --ui` serves):
cross-site, rebinding and tokenless requests get 403, other content types 415; every bad
field gets a 4xx that names it; and a seeded battery of mutated requests (the HTTP part
of the fuzz suite) gets no 5xx and leaves the robot's gains and task untouched.
"""

from __future__ import annotations

import json
import random
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from modbot.mechatronic import names
from modbot.ui.security import AccessError, AccessPolicy

from .support import RobotThread

HOST = "http://127.0.0.1:8765"
WS = "ws://127.0.0.1:8765/ws"
FIELD_OF_ROUTE = {
    "/api/task/check": "points",
    "/api/task/run": "points",
    "/api/modules/x/gains": "gains",
    "/api/modules/x/controller": "kind",
}


@pytest.fixture
def bare(robot: RobotThread) -> Iterator[TestClient]:
    """A client that sends only what each test adds: no token, no origin."""
    assert robot.app is not None
    with TestClient(robot.app, base_url=HOST) as client:
        yield client


@pytest.fixture
def client(robot: RobotThread) -> Iterator[TestClient]:
    assert robot.app is not None
    with TestClient(robot.app, base_url=HOST, headers={"X-Modbot-Token": robot.token}) as client:
        yield client


def reason(response: Any) -> str:
    return str(response.json()["detail"]["reason"])


def test_without_the_token_every_api_call_and_the_websocket_are_refused(
    bare: TestClient, robot: RobotThread
) -> None:
    assert bare.get("/").status_code == 200  # the page itself carries no state
    for method, path in (("GET", "/api/snapshot"), ("POST", "/api/task/stop"),
                         ("POST", "/api/modules/x/gains"), ("GET", "/api/messages")):
        answer = bare.request(method, path)
        assert answer.status_code == 403 and "token" in reason(answer), path
    wrong = bare.get("/api/snapshot", headers={"Authorization": "token not-the-token-at-all"})
    assert wrong.status_code == 403 and "wrong token" in reason(wrong)
    for header in ({"Authorization": f"token {robot.token}"},
                   {"Authorization": f"Bearer {robot.token}"},
                   {"X-Modbot-Token": robot.token}):
        assert bare.get("/api/snapshot", headers=header).status_code == 200
    assert bare.get(f"/api/snapshot?token={robot.token}").status_code == 200
    with pytest.raises(WebSocketDisconnect) as refused, bare.websocket_connect(WS):
        pass
    assert refused.value.code == 1008 and "token" in refused.value.reason
    with bare.websocket_connect(f"{WS}?token={robot.token}") as socket:
        assert socket.receive_json()["type"] == "snapshot"


def test_a_foreign_origin_or_host_is_refused_even_with_the_token(client: TestClient) -> None:
    leader_busy_before = client.get("/api/snapshot").json()["robots"][names.DEFAULT_ROBOT]["task"]
    evil = {"Origin": "http://evil.example", "Content-Type": "text/plain"}
    run = client.post("/api/task/run", content=b'{"points": []}', headers=evil)
    assert run.status_code == 403 and "Origin" in reason(run)
    gains = client.post("/api/modules/x/gains", json={"gains": {"kd": 1.0}},
                        headers={"Origin": "http://evil.example"})
    assert gains.status_code == 403 and "evil.example" in reason(gains)
    rebound = client.get("/api/snapshot", headers={"Host": "evil.example:8765"})
    assert rebound.status_code == 403 and "Host" in reason(rebound)
    same_site = client.get("/api/snapshot", headers={"Origin": HOST})
    assert same_site.status_code == 200
    with pytest.raises(WebSocketDisconnect) as refused, client.websocket_connect(
        WS, headers={"Origin": "http://evil.example"}
    ):
        pass
    assert "Origin" in refused.value.reason
    after = client.get("/api/snapshot").json()["robots"][names.DEFAULT_ROBOT]["task"]
    assert after == leader_busy_before  # nothing ran


def test_a_body_that_is_not_declared_json_is_refused(client: TestClient) -> None:
    for content_type in ("text/plain", "application/x-www-form-urlencoded",
                         "multipart/form-data", ""):
        answer = client.post("/api/task/check", content=b'{"points": [], "times": []}',
                             headers={"Content-Type": content_type})
        assert answer.status_code == 415 and "Content-Type" in reason(answer), content_type
    huge = client.post("/api/task/check", content=b" " * (2 * 1024 * 1024),
                       headers={"Content-Type": "application/json"})
    assert huge.status_code == 413


def test_no_token_off_loopback_refuses_to_start() -> None:
    for host in ("0.0.0.0", "192.168.1.20", "::"):
        with pytest.raises(AccessError, match="needs a token"):
            AccessPolicy.for_bind(host, None)
    assert AccessPolicy.for_bind("127.0.0.1", None).token is None
    assert AccessPolicy.for_bind("0.0.0.0", "t" * 32).hosts is None  # the token protects it
    with pytest.raises(AccessError, match="at least 16"):
        AccessPolicy.for_bind("127.0.0.1", "short")


@pytest.mark.parametrize("module_id", ["-z", "%00", "é", "a" * 10_000, "a b", "x.resource"])
def test_a_bad_module_id_is_a_400_naming_it(client: TestClient, module_id: str) -> None:
    for method, path, body in (("GET", "control", None),
                               ("POST", "gains", {"gains": {"kd": 1.0}}),
                               ("POST", "controller", {"kind": "ct"})):
        answer = client.request(method, f"/api/modules/{module_id}/{path}", json=body)
        assert answer.status_code == 400, (module_id, path, answer.text)
        assert "module_id" in reason(answer)


@pytest.mark.parametrize(
    ("path", "body", "field"),
    [
        ("/api/modules/x/gains", '{"gains": {"kd": NaN}}', "JSON"),
        ("/api/modules/x/gains", '{"gains": {"kd": Infinity}}', "JSON"),
        ("/api/modules/x/gains", '{"gains": {"kd": 1e300}}', "kd"),
        ("/api/modules/x/gains", '{"gains": {"kd": ' + "9" * 400 + "}}", "kd"),
        ("/api/modules/x/gains", '{"gains": {"kd": "80"}}', "kd"),
        ("/api/modules/x/gains", '{"gains": {"no_such": 1}}', "no_such"),
        ("/api/modules/x/gains", '{"gains": []}', "gains"),
        ("/api/modules/x/controller", '{"kind": "lqr"}', "kind"),
        ("/api/modules/x/controller", '{"kind": "pid", "gains": {"kp": -1}}', "kp"),
        ("/api/task/run", json.dumps({"points": [[0.1, 0.1, 0.1], [0.2, 0.2, 0.2]],
                                      "times": [0, 2], "controller": "lqr"}), "controller"),
        ("/api/task/run", json.dumps({"points": [[0.1, 0.1, 0.1], [0.2, 0.2, 0.2]],
                                      "times": [0, 2], "spline": "cubic"}), "spline"),
        ("/api/task/check", '{"points": [[0.1, 0.1, ' + "9" * 400 + "]], \"times\": [0]}",
         "key point 0 z"),
        ("/api/task/check", json.dumps({"points": [[0.1, 0.1, 0.1]] * 1001,
                                        "times": list(range(1001))}), "limit is 1000"),
        ("/api/task/check", "[" * 5000 + "]" * 5000, "nested"),
        ("/api/task/check", '{"a":' * 100 + "1" + "}" * 100, "nested"),
        ("/api/task/check", "\xff\xfe{", "JSON"),
    ],
)
def test_every_bad_field_gets_a_4xx_naming_it(
    client: TestClient, path: str, body: str, field: str
) -> None:
    before = client.get("/api/modules/x/control").json()["status"]
    answer = client.post(path, content=body.encode("utf-8", "surrogateescape"),
                         headers={"Content-Type": "application/json"})
    assert 400 <= answer.status_code < 500, answer.text
    assert field in reason(answer), reason(answer)
    after = client.get("/api/modules/x/control").json()["status"]
    assert (after["controller"], after["gains"]) == (before["controller"], before["gains"])


def test_the_control_status_states_each_gains_range(client: TestClient) -> None:
    answer = client.get("/api/modules/x/control").json()
    ranges = answer["gain_ranges"]
    assert set(ranges) == set(answer["status"]["gains"])
    for name, (low, high) in ranges.items():
        assert low <= answer["status"]["gains"][name] <= high, name


# -- the HTTP part of the fuzz suite -----------------------------------------------------

_NASTY: list[Any] = [
    None, True, -1, 0, 10**400, -(10**400), 1e308, -0.0, "", "é", "\x00", "a" * 10_000,
    "-z", [], {}, [[]], [None], {"": None}, "NaN", [1e308] * 3,
]


def _mutate(value: Any, rng: random.Random, depth: int = 0) -> Any:
    """A copy of a JSON value with some leaves and containers swapped for nasty ones."""
    if rng.random() < 0.15 or depth > 4:
        return rng.choice(_NASTY)
    if isinstance(value, dict):
        out = {k: _mutate(v, rng, depth + 1) for k, v in value.items() if rng.random() > 0.1}
        if rng.random() < 0.2:
            out[rng.choice(["gains", "kind", "points", "times", "spline", "x" * 300])] = \
                rng.choice(_NASTY)
        return out
    if isinstance(value, list):
        return [_mutate(v, rng, depth + 1) for v in value if rng.random() > 0.1]
    return value


def _raw_mutation(text: str, rng: random.Random) -> bytes:
    """A byte-level mutation: truncation, a flipped byte, NaN or a huge integer spliced in."""
    data = bytearray(text.encode())
    choice = rng.randrange(4)
    if choice == 0:
        return bytes(data[: rng.randrange(len(data) + 1)])
    if choice == 1:
        data[rng.randrange(len(data))] = rng.randrange(256)
        return bytes(data)
    position = rng.randrange(len(data) + 1)
    insert = b"NaN" if choice == 2 else b"9" * rng.choice([20, 400, 5000])
    return bytes(data[:position] + insert + data[position:])


def test_a_seeded_battery_of_mutated_requests_gets_no_5xx(client: TestClient) -> None:
    rng = random.Random(1212)
    seeds = {
        "/api/task/check": {"points": [[0.1, 0.1, 0.1], [0.2, 0.2, 0.2]], "times": [0, 2]},
        "/api/modules/x/gains": {"gains": {"kd": 100.0, "lam": 20.0}},
        "/api/modules/z/controller": {"kind": "ct", "gains": {"kd": 100.0}},
        "/api/task/run": {"points": [[0.1, 0.1, 0.1], [0.2, 0.2, 0.2]], "times": [0, 2],
                          "spline": "natural", "controller": "ct"},
    }
    before = client.get("/api/modules/x/control").json()["status"]["gains"]
    statuses: dict[int, int] = {}
    for trial in range(150):
        path = rng.choice(sorted(seeds))
        if path == "/api/task/run" or rng.random() < 0.5:
            body = json.dumps(_mutate(seeds[path], rng)).encode()
        else:
            body = _raw_mutation(json.dumps(seeds[path]), rng)
        if path == "/api/task/run":  # never actually send a task to the robot
            parsed = json.loads(body)
            if isinstance(parsed, dict):
                body = json.dumps({**parsed, "controller": "lqr"}).encode()
        answer = client.post(path, content=body, headers={"Content-Type": "application/json"})
        statuses[answer.status_code] = statuses.get(answer.status_code, 0) + 1
        assert answer.status_code < 500, (trial, path, body[:200], answer.text[:300])
        if answer.status_code >= 400:
            assert reason(answer), (trial, path)
        if path.endswith("/gains") and answer.status_code == 200:  # a valid change: undo it
            client.post(path, json={"gains": before})
    print(f"\nHTTP fuzz, 150 requests: status counts {dict(sorted(statuses.items()))}")
    assert client.get("/api/snapshot").json()["robots"][names.DEFAULT_ROBOT]["task"] is None
    assert client.get("/api/modules/x/control").json()["status"]["gains"] == before
