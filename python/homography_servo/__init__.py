"""homography_servo: homography-based (2.5D) visual servoing of a camera-in-hand arm with
concurrent-learning depth identification (Parikh, Kamalapurkar, Chen, Dixon), simulated
end to end, from Python.

- ``run(scenario, ...)`` runs a scenario as the CLI does and returns a ``Run`` (summary,
  stop reason, telemetry as numpy arrays).
- ``Scenario.from_file`` / ``Scenario.from_toml`` / ``scenario.set(key, value)`` load and
  change scenarios with the CLI's validation and messages.
- ``Sim(scenario)`` steps the same loop one camera frame per call, with a camera twist or
  joint velocities of your own (or the scenario's law), through the same limits and
  dynamics.
- ``check``, ``sweep`` and ``compare`` wrap the CLI's subcommands.

Errors: ``ScenarioError`` (bad scenario), ``RunError`` (a run that cannot start or go on),
``ValueError`` (bad arguments, e.g. a command of the wrong length).
"""

from ._native import (
    Observation,
    Run,
    RunError,
    Scenario,
    ScenarioError,
    Servo,
    Sim,
    check,
    compare,
    run,
    sweep,
)

__all__ = [
    "Observation",
    "Run",
    "RunError",
    "Scenario",
    "ScenarioError",
    "Servo",
    "Sim",
    "check",
    "compare",
    "run",
    "sweep",
]
