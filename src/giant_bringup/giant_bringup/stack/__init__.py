"""giant_bringup: the GIANT stack as separate ROS 2 processes over DDS (README "Bringup").

Public API (the CLI ``giant_bringup`` is a thin wrapper)::

    from giant_bringup.stack import Bringup, load_config
    with Bringup(load_config(overrides={"agents": 5, "episodes": 2})) as b:
        run = b.run()          # run.exit_code, run.metrics, run.episodes, run.events

The names are imported on first use, so that ``giant_bringup --help`` and the launch file
(which needs only the config and the layout) do not load the evaluation stack.
"""

from importlib import import_module

_EXPORTS = {"BringupConfig": "config", "load_config": "config", "Bringup": "runner",
            "BringupError": "runner", "ExitCode": "runner", "RunResult": "runner",
            "StopRequestedError": "runner"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
