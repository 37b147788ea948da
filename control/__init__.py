"""control: the wave-robot environment, the tasks, policies, and layout optimization (GBO).

``make_env(config, task)`` is a gymnasium environment over the FDTD solver; ``optimize_layout``
optimizes a static layout on the T-matrix solution with analytic gradients; ``control.scenarios``
holds the world of docs/scenarios.md (the configurations, the robot's limits, the named streams).
"""

from common.lazy import lazy_exports

# every public name and the module that defines it, imported on first use: `import control.scenarios`
# (all a trained model needs) then loads neither the environment, the FDTD nor gymnasium
__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "make_env": "env",
        "WaveEnv": "env",
        "TASKS": "tasks",
        "Task": "tasks",
        "get_task": "tasks",
        "Robot": "robot",
        "TaskSpec": "families",
        "TaskFamily": "families",
        "FAMILIES": "families",
        "get_family": "families",
        "ActionProjector": "feasibility",
        "RandomPolicy": "policies",
        "StaticPolicy": "policies",
        "TravelHoldPolicy": "policies",
        "ExploringPolicy": "policies",
        "DescentPolicy": "descent",
        "evaluate": "evaluation",
        "Rollout": "evaluation",
        "optimize_layout": "gbo",
        "optimize_layouts": "gbo",
        "GBOResult": "gbo",
        "RandomShootingMPC": "mpc",
        "GradientMPC": "mpc",
        "GoalSearch": "goal",
        "SteadyOracle": "oracle",
    },
)
