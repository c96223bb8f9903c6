"""The public names of `modbot` are a promise: removing one breaks users."""

import modbot


def test_public_api_is_pinned() -> None:
    assert sorted(modbot.__all__) == sorted(
        [
            "Assembly",
            "AssemblyError",
            "Catalogue",
            "CatalogueError",
            "ModbotError",
            "Robot",
            "UnreachableError",
            "load",
            "load_assembly",
            "load_catalogue",
            "recognise_structure",
        ]
    )
    for name in modbot.__all__:
        assert hasattr(modbot, name), name


def test_every_model_error_is_a_modbot_error() -> None:
    for error in (modbot.AssemblyError, modbot.CatalogueError, modbot.UnreachableError):
        assert issubclass(error, modbot.ModbotError)
