"""What the dashboard knows of the platform: agents, robots, runs — plain JSON-ready data.

Fed by the dashboard agent (yellow-pages membership notices, the leader's RobotStatus,
the last run's outcome) and read whole by every browser that connects (the snapshot), so
a page opened mid-run shows the same as one that was open from the start.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

#: Leave reasons after which an agent counts as lost rather than gone on purpose.
LOST_REASONS = ("lease-expired", "gone")


@dataclass
class DashboardState:
    """The latest picture; every method is called on the platform's loop."""

    agents: dict[str, dict[str, Any]] = field(default_factory=dict)
    robots: dict[str, dict[str, Any]] = field(default_factory=dict)
    models: dict[str, dict[str, Any]] = field(default_factory=dict)
    runs: dict[str, dict[str, Any]] = field(default_factory=dict)
    history: deque[dict[str, Any]] = field(default_factory=lambda: deque(maxlen=50))
    platforms: dict[str, dict[str, Any]] = field(default_factory=dict)

    def on_membership(self, notice: dict[str, Any], now: float) -> dict[str, Any] | None:
        """Apply a yellow-pages notice; returns the agent's new entry (None if malformed)."""
        registration = notice.get("registration")
        if not isinstance(registration, dict) or not isinstance(registration.get("agent"), str):
            return None
        name = registration["agent"]
        event = notice.get("event")
        reason = str(notice.get("reason", ""))
        entry = {
            "name": name,
            "local": name.partition("@")[0],
            "host": name.partition("@")[2],
            "skills": [s.get("name") for s in registration.get("skills", [])
                       if isinstance(s, dict)],
            "areas": list(registration.get("areas", [])),
            "properties": registration.get("properties", {}),
            "state": "registered",
            "reason": reason,
            "since": now,
        }
        if event == "leave":
            entry["state"] = "lost" if reason in LOST_REASONS else "left"
        self.agents[name] = entry
        return entry

    def on_status(self, status: dict[str, Any], now: float) -> bool:
        """Apply a RobotStatus; True when the robot's structure changed (re-derived)."""
        robot = str(status.get("robot", ""))
        previous = self.robots.get(robot)
        self.robots[robot] = status
        task = status.get("task")
        if isinstance(task, dict) and task.get("state") in ("succeeded", "failed", "stopped"):
            self.runs[robot] = task
        changed = previous is None or _structure(previous) != _structure(status)
        if changed:
            self.history.appendleft(
                {
                    "time": now,
                    "robot": robot,
                    "state": status.get("state"),
                    "geometry": status.get("geometry"),
                    "modules": _chain(status),
                    "configuration_ms": status.get("configuration_ms"),
                }
            )
        return changed

    def hosts(self) -> set[str]:
        """Every host (platform) the registrations and the robots' modules name."""
        found = set()
        for entry in self.agents.values():
            host = (entry.get("properties") or {}).get("host")
            if isinstance(host, str) and host:
                found.add(host)
        for status in self.robots.values():
            for module in status.get("modules", []):
                if isinstance(module, dict) and module.get("host"):
                    found.add(str(module["host"]))
        return found

    def on_platform(self, host: str, described: Any, problem: str) -> bool:
        """Apply a platform's ``describe`` answer (None: it did not answer); True if changed."""
        if isinstance(described, dict):
            entry: dict[str, Any] = {
                "platform": host,
                "reachable": True,
                "transport": described.get("transport"),
                "clock": described.get("clock"),
                "agents": [
                    {
                        "name": a.get("name"),
                        "class": a.get("class"),
                        "state": a.get("state"),
                        "skills": [s.get("name") for s in a.get("skills", [])
                                   if isinstance(s, dict)],
                    }
                    for a in described.get("agents", [])
                    if isinstance(a, dict)
                ],
            }
        else:
            previous = self.platforms.get(host)
            entry = {**(previous or {"platform": host, "agents": []}),
                     "reachable": False, "problem": problem}
        changed = self.platforms.get(host) != entry
        self.platforms[host] = entry
        return changed

    def areas(self) -> dict[str, int]:
        """Yellow-pages areas with their registered (not lost) member counts."""
        counts: dict[str, int] = {}
        for entry in self.agents.values():
            if entry["state"] != "registered":
                continue
            for area in entry["areas"]:
                counts[area] = counts.get(area, 0) + 1
        return dict(sorted(counts.items()))

    def snapshot(self) -> dict[str, Any]:
        """Everything a browser needs to draw the page from scratch."""
        return {
            "agents": sorted(self.agents.values(), key=lambda a: a["name"]),
            "areas": self.areas(),
            "robots": self.robots,
            "models": self.models,
            "runs": self.runs,
            "history": list(self.history),
            "platforms": self.platforms,
        }


def _chain(status: dict[str, Any]) -> list[str]:
    """The active modules base to tip."""
    active = [
        m for m in status.get("modules", [])
        if isinstance(m, dict) and m.get("state") == "active" and isinstance(m.get("joint"), int)
    ]
    return [str(m.get("id")) for m in sorted(active, key=lambda m: int(m["joint"]))]


def _structure(status: dict[str, Any]) -> tuple[Any, ...]:
    modules = tuple(
        (m.get("id"), m.get("state")) for m in status.get("modules", []) if isinstance(m, dict)
    )
    operational = status.get("state") in ("ready", "moving")
    return status.get("geometry"), str(status.get("dh")), modules, operational
