"""control: the wave-robot environment, the tasks, policies, and layout optimization (GBO).

``make_env(config, task)`` is a gymnasium environment over the FDTD solver; ``optimize_layout``
optimizes a static layout on the T-matrix solution with analytic gradients.
"""

from .descent import DescentPolicy
from .env import WaveEnv, make_env
from .evaluation import Rollout, evaluate
from .feasibility import ActionProjector
from .gbo import GBOResult, optimize_layout, optimize_layouts
from .goal import GoalSearch
from .mpc import GradientMPC, RandomShootingMPC
from .oracle import SteadyOracle
from .policies import ExploringPolicy, RandomPolicy, StaticPolicy, TravelHoldPolicy
from .robot import Robot
from .tasks import TASKS, Task, get_task

__all__ = [
    "make_env",
    "WaveEnv",
    "TASKS",
    "Task",
    "get_task",
    "Robot",
    "ActionProjector",
    "RandomPolicy",
    "StaticPolicy",
    "TravelHoldPolicy",
    "ExploringPolicy",
    "DescentPolicy",
    "evaluate",
    "Rollout",
    "optimize_layout",
    "optimize_layouts",
    "GBOResult",
    "RandomShootingMPC",
    "GradientMPC",
    "GoalSearch",
    "SteadyOracle",
]
