"""The distributed runtime: the same robot agents with each module in its own process.

Process entry points and their wiring over Zenoh: the world server (the simulated physical
robot, `modbot world`), the module host (`modbot module`), the leader host (`modbot leader`)
and the task client (`modbot follow`). Kept import-light: the command line imports these
modules only when a subcommand runs.
"""
