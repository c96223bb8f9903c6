"""An atomic skill that vets its arguments before it runs, so bad input is refused.

FIPA Request distinguishes *refuse* (the request itself is unacceptable: answered at once,
nothing was done) from *failure* (the action was attempted and went wrong). A module asked
for gains that are out of range, or for a trajectory that leaves its travel, must refuse
with the reason; the generic `AtomicSkill` only refuses for missing or unknown argument
names, so `CheckedSkill` adds a ``check(args)`` step whose `ModbotError` becomes the refusal.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from modbot.agents import AtomicSkill, SkillError
from modbot.agents.message import JSONValue
from modbot.errors import ModbotError


class CheckedSkill(AtomicSkill):
    """`AtomicSkill` whose ``check(args)`` runs at validation; its error is the refusal."""

    def __init__(
        self,
        name: str,
        function: Callable[..., Any],
        check: Callable[[dict[str, JSONValue]], None],
        **options: Any,
    ) -> None:
        super().__init__(name, function, **options)
        self._check = check

    def validate(self, args: dict[str, JSONValue]) -> None:
        super().validate(args)
        try:
            self._check(args)
        except SkillError:
            raise
        except ModbotError as error:
            raise SkillError(str(error)) from None
