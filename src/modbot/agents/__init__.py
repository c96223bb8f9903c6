"""modbot's generic multi-agent platform (FIPA ACL, behaviours, protocols, yellow pages).

It knows nothing about robots. See the README section "agents" for a tour.
"""

from modbot.agents.agent import Agent
from modbot.agents.aid import AgentId
from modbot.agents.auth import PlatformKey
from modbot.agents.behaviours import (
    Behaviour,
    CyclicBehaviour,
    FSMBehaviour,
    FunctionBehaviour,
    OneShotBehaviour,
    ParallelBehaviour,
    SequentialBehaviour,
    TickerBehaviour,
    WakerBehaviour,
)
from modbot.agents.clock import (
    Clock,
    SimulatedClock,
    VirtualTimeEventLoop,
    WallClock,
    run_realtime,
    run_simulated,
)
from modbot.agents.composite_skills import CompositeSkill, DecisionSkill, skill_from_json
from modbot.agents.contract_net import ContractNetResult
from modbot.agents.distribution import AgentClassRegistry, AgentDescription, DistributionAgent
from modbot.agents.errors import (
    AgentError,
    AuthenticationError,
    ContractNetFailed,
    DistributionError,
    ExpressionError,
    InvalidAgentId,
    LifecycleError,
    MessageError,
    NotUnderstood,
    PlatformError,
    ProtocolError,
    RequestFailed,
    RequestRefused,
    RequestTimeout,
    SimulationStalled,
    SkillError,
)
from modbot.agents.inprocess import InProcessNetwork, InProcessTransport
from modbot.agents.lifecycle import AgentState
from modbot.agents.message import AclMessage, Performative
from modbot.agents.platform import Platform
from modbot.agents.skills import AtomicSkill, Skill, SkillSpec, native_skill
from modbot.agents.subscription import Subscription
from modbot.agents.tap import MessageTap
from modbot.agents.template import MessageTemplate
from modbot.agents.topics import TopicSubscription
from modbot.agents.transport import Transport
from modbot.agents.wire import decode_message, encode_message
from modbot.agents.yellow_pages import Registration, YellowPages, YellowPagesClient
from modbot.agents.zenoh_transport import ZenohTransport, zenoh_config

__all__ = [
    "AclMessage",
    "Agent",
    "AgentClassRegistry",
    "AgentDescription",
    "AgentError",
    "AgentId",
    "AgentState",
    "AtomicSkill",
    "AuthenticationError",
    "Behaviour",
    "Clock",
    "CompositeSkill",
    "ContractNetFailed",
    "ContractNetResult",
    "CyclicBehaviour",
    "DecisionSkill",
    "DistributionAgent",
    "DistributionError",
    "ExpressionError",
    "FSMBehaviour",
    "FunctionBehaviour",
    "InProcessNetwork",
    "InProcessTransport",
    "InvalidAgentId",
    "LifecycleError",
    "MessageError",
    "MessageTap",
    "MessageTemplate",
    "NotUnderstood",
    "OneShotBehaviour",
    "ParallelBehaviour",
    "Performative",
    "Platform",
    "PlatformError",
    "PlatformKey",
    "ProtocolError",
    "Registration",
    "RequestFailed",
    "RequestRefused",
    "RequestTimeout",
    "SequentialBehaviour",
    "SimulatedClock",
    "SimulationStalled",
    "Skill",
    "SkillError",
    "SkillSpec",
    "Subscription",
    "TickerBehaviour",
    "TopicSubscription",
    "Transport",
    "VirtualTimeEventLoop",
    "WakerBehaviour",
    "WallClock",
    "YellowPages",
    "YellowPagesClient",
    "ZenohTransport",
    "decode_message",
    "encode_message",
    "native_skill",
    "run_realtime",
    "run_simulated",
    "skill_from_json",
    "zenoh_config",
]
