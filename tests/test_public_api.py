"""The public names of `modbot` are a promise: removing one breaks users."""

import modbot


def test_public_api_is_pinned() -> None:
    assert sorted(modbot.__all__) == sorted(
        [
            "ModbotError",
        ]
    )
    for name in modbot.__all__:
        assert hasattr(modbot, name), name
