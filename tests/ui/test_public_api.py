"""The dashboard's public names are a promise: removing one breaks users."""

import modbot.ui


def test_public_api_is_pinned() -> None:
    assert sorted(modbot.ui.__all__) == sorted(
        [
            "DEFAULT_HOST",
            "DEFAULT_PORT",
            "Client",
            "Dashboard",
            "DashboardAgent",
            "DashboardServer",
            "Hub",
            "RobotRecogniser",
            "ServeError",
            "TaskCheck",
            "TaskError",
            "check_task",
            "create_app",
        ]
    )
    for name in modbot.ui.__all__:
        assert hasattr(modbot.ui, name), name
    assert modbot.ui.DEFAULT_HOST == "127.0.0.1"


def test_errors_are_modbot_errors() -> None:
    from modbot.errors import ModbotError

    assert issubclass(modbot.ui.TaskError, ModbotError)
    assert issubclass(modbot.ui.ServeError, ModbotError)
