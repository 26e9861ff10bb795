"""Task registry: env factories, basic and target costs, shipped demos and experts."""

from trainer.tasks.base import (
    CostFn,
    CostReward,
    NoReward,
    PPOSettings,
    Task,
    all_tasks,
    get_task,
    physical_state,
    register,
    require_transfer,
)

__all__ = [
    "CostFn",
    "CostReward",
    "NoReward",
    "PPOSettings",
    "Task",
    "all_tasks",
    "get_task",
    "physical_state",
    "register",
    "require_transfer",
]
