"""ACL messages, their one wire encoding and templates."""

import json

import numpy as np
import pytest

from modbot.agents import (
    AclMessage,
    AgentId,
    InvalidAgentId,
    MessageError,
    MessageTemplate,
    Performative,
    decode_message,
    encode_message,
)
from modbot.agents.wire import MalformedMessage


def test_agent_ids_are_names_with_an_optional_host_part() -> None:
    aid = AgentId("m1.resource@robot1")
    assert (aid.local, aid.host) == ("m1.resource", "robot1")
    assert AgentId("yp").host == ""
    for bad in ["", "a b", "a@b@c", "@robot", "a/b", "x*", ".hidden"]:
        with pytest.raises(InvalidAgentId, match="agent name"):
            AgentId(bad)


def test_reply_fills_receiver_protocol_conversation_and_in_reply_to() -> None:
    request = AclMessage.create(
        "request",
        "leader@pc",
        "m1@robot",
        {"action": "move"},
        protocol="fipa-request",
        conversation_id="c1",
        reply_with="r1",
        ontology="robot",
    )
    reply = request.reply(Performative.AGREE)
    assert reply.sender == AgentId("m1@robot")
    assert reply.receivers == (AgentId("leader@pc"),)
    assert (reply.protocol, reply.conversation_id, reply.in_reply_to, reply.ontology) == (
        "fipa-request",
        "c1",
        "r1",
        "robot",
    )
    group = AclMessage.create("inform", "a", ["b", "c"])
    with pytest.raises(MessageError, match="pass sender"):
        group.reply("agree")
    assert group.reply("agree", sender=AgentId("c")).sender == AgentId("c")


def test_every_fipa_performative_round_trips_through_the_wire() -> None:
    for act in Performative:
        message = AclMessage.create(
            act,
            "a@x",
            ["b@y", "c@y"],
            {"n": [1, 2.5, None, True, "s"], "nested": {"k": "v"}},
            protocol="p",
            conversation_id="conv",
            reply_with="rw",
            in_reply_to="irt",
            reply_by=12.5,
            reply_to=["d"],
        )
        assert decode_message(encode_message(message)) == message


def test_unknown_performatives_are_refused_when_building() -> None:
    with pytest.raises(MessageError, match="performative 'shout'"):
        AclMessage.create("shout", "a", "b")


def test_non_json_content_is_refused_naming_the_field_and_the_fix() -> None:
    message = AclMessage.create("inform", "a", "b", {"q": np.zeros(3)})
    with pytest.raises(MessageError, match=r"content\.q.*numpy.*tolist"):
        encode_message(message)
    with pytest.raises(MessageError, match="NaN"):
        encode_message(AclMessage.create("inform", "a", "b", [float("nan")]))
    with pytest.raises(MessageError, match="key 1"):
        encode_message(AclMessage.create("inform", "a", "b", {1: "x"}))


@pytest.mark.parametrize(
    ("wire", "problem"),
    [
        (b"not json", "malformed"),
        (b"[1,2]", "malformed"),
        (
            json.dumps({"acl": 1, "performative": "shout", "sender": "a", "receivers": ["b"]}),
            "performative",
        ),
        (
            json.dumps({"acl": 1, "performative": "inform", "sender": "a", "receivers": []}),
            "receivers",
        ),
        (
            json.dumps(
                {
                    "acl": 1,
                    "performative": "inform",
                    "sender": "a",
                    "receivers": ["b"],
                    "colour": "red",
                }
            ),
            "colour",
        ),
        (
            json.dumps({"acl": 2, "performative": "inform", "sender": "a", "receivers": ["b"]}),
            "acl",
        ),
        (
            json.dumps({"acl": 1, "performative": "inform", "sender": "a b", "receivers": ["b"]}),
            "agent name",
        ),
    ],
)
def test_malformed_wire_messages_are_rejected_naming_the_field(
    wire: bytes | str, problem: str
) -> None:
    data = wire.encode() if isinstance(wire, str) else wire
    with pytest.raises(MalformedMessage, match=problem):
        decode_message(data)


def test_a_malformed_message_still_names_its_sender_for_the_not_understood_reply() -> None:
    data = json.dumps(
        {
            "acl": 1,
            "performative": "shout",
            "sender": "a@x",
            "receivers": ["b"],
            "reply-with": "t1",
            "conversation-id": "c9",
        }
    ).encode()
    with pytest.raises(MalformedMessage) as caught:
        decode_message(data)
    assert caught.value.sender == AgentId("a@x")
    assert (caught.value.reply_with, caught.value.conversation_id) == ("t1", "c9")


def test_templates_match_on_act_sender_protocol_and_conversation_and_combine() -> None:
    message = AclMessage.create("inform", "a", "b", protocol="fipa-request", conversation_id="c1")
    assert MessageTemplate.of("inform").match(message)
    assert MessageTemplate.of({"inform", "failure"}, sender="a").match(message)
    assert not MessageTemplate.of("failure").match(message)
    assert not MessageTemplate.of(sender="z").match(message)
    assert MessageTemplate(protocol="fipa-request", conversation_id="c1").match(message)
    assert not MessageTemplate(conversation_id="c2").match(message)
    either = MessageTemplate.of("failure") | MessageTemplate(protocol="fipa-request")
    assert either.match(message)
    both = MessageTemplate.of("inform") & MessageTemplate(protocol="other")
    assert not both.match(message)
    assert (~MessageTemplate.of("failure")).match(message)
