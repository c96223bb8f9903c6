"""The web dashboard: see the modules and agents, enter key points, tune gains, watch the robot.

`DashboardServer(platform, model_source=...)` adds a `DashboardAgent` to a running platform
and serves the page (FastAPI + one WebSocket, a bundled front end that works offline) on the
same event loop. See the README section "ui".
"""

from modbot.ui.agent import DashboardAgent
from modbot.ui.app import Dashboard, create_app
from modbot.ui.hub import Client, Hub
from modbot.ui.recogniser import RobotRecogniser
from modbot.ui.server import DEFAULT_HOST, DEFAULT_PORT, DashboardServer, ServeError
from modbot.ui.task import TaskCheck, TaskError, check_task

__all__ = [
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
