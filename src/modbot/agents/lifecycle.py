"""The FIPA agent lifecycle (FIPA SC00023K, JADE's Fig. of states) with its legal moves only."""

from __future__ import annotations

from enum import StrEnum

from modbot.agents.errors import LifecycleError


class AgentState(StrEnum):
    """Where an agent is in its life."""

    INITIATED = "initiated"  # built, not yet started on a platform
    ACTIVE = "active"  # behaviours run, messages are delivered
    SUSPENDED = "suspended"  # behaviours paused until resume(); messages queue up
    WAITING = "waiting"  # behaviours paused until a message arrives or wake()
    TRANSIT = "transit"  # moving to another host (see Agent.migrate)
    DELETED = "deleted"  # gone for good


#: state → {state it may move to: FIPA action name}
TRANSITIONS: dict[AgentState, dict[AgentState, str]] = {
    AgentState.INITIATED: {AgentState.ACTIVE: "invoke", AgentState.DELETED: "destroy"},
    AgentState.ACTIVE: {
        AgentState.SUSPENDED: "suspend",
        AgentState.WAITING: "wait",
        AgentState.TRANSIT: "move",
        AgentState.DELETED: "destroy",
    },
    AgentState.SUSPENDED: {AgentState.ACTIVE: "resume", AgentState.DELETED: "destroy"},
    AgentState.WAITING: {AgentState.ACTIVE: "wake up", AgentState.DELETED: "destroy"},
    AgentState.TRANSIT: {AgentState.ACTIVE: "execute", AgentState.DELETED: "destroy"},
    AgentState.DELETED: {},
}


def check_transition(agent: str, current: AgentState, target: AgentState) -> None:
    """Raise `LifecycleError` unless FIPA allows ``current`` → ``target``."""
    if target not in TRANSITIONS[current]:
        allowed = ", ".join(f"{s.value} ({a})" for s, a in TRANSITIONS[current].items())
        raise LifecycleError(
            f"agent {agent}: cannot go from {current.value} to {target.value}; "
            f"from {current.value} it may go to: {allowed or 'nowhere (it is deleted)'}"
        )
