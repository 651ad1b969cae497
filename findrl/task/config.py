"""The task of a composed Hydra config (:func:`task_of`): its errors name the task's YAML."""

from __future__ import annotations

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from findrl.paths import CONF_DIR
from findrl.task.spec import FindTask, task_from_dict


def task_of(cfg: DictConfig) -> FindTask:
    """The task of a composed config; its errors name the task's YAML file."""
    source = "task"
    if HydraConfig.initialized():
        choice = HydraConfig.get().runtime.choices.get("task")
        if choice:
            source = str(CONF_DIR / "task" / f"{choice}.yaml")
    return task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), source=source)
