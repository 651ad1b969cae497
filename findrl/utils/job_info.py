"""Where a Hydra job ran: ``.hydra/job.json`` in the job's folder, written by the process that
runs the job (a Ray worker, a submitit or Slurm job, a joblib worker or the driver itself).

Enable it on any run or multirun with ``hydra/callbacks=job_info`` (conf/hydra/callbacks/
job_info.yaml). The file holds the process id, its parent's, the host, the launcher chosen,
Hydra's job number and overrides and, where the job runs under one, the engine's own ids:
Ray's runtime context (job, node, worker and task ids) or submitit's job environment (job id,
rank), and ``SLURM_JOB_ID``. Scale-out tests read it to tell that a job really ran in a worker.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from hydra.types import TaskFunction
from omegaconf import DictConfig, OmegaConf

from findrl.utils.atomic import atomic_write_text

log = logging.getLogger(__name__)

#: The file's name, in the job's ``hydra.output_subdir`` (``.hydra``).
JOB_INFO = "job.json"


def _ray_info() -> dict[str, Any] | None:
    """Ray's runtime context when this process is a Ray worker running a task, else None."""
    ray = sys.modules.get("ray")
    if ray is None or not ray.is_initialized():
        return None
    ctx = ray.get_runtime_context()
    task_id = ctx.get_task_id()
    if task_id is None:  # the driver, not a worker
        return None
    return {
        "job_id": ctx.get_job_id(),
        "node_id": ctx.get_node_id(),
        "worker_id": ctx.get_worker_id(),
        "task_id": task_id,
    }


def _submitit_info() -> dict[str, Any] | None:
    """submitit's job environment when this process is a submitit job, else None."""
    submitit = sys.modules.get("submitit")
    if submitit is None:
        return None
    try:
        env = submitit.JobEnvironment()
    except RuntimeError:  # not inside a submitit job
        return None
    return {
        "job_id": str(env.job_id),
        "global_rank": env.global_rank,
        "num_tasks": env.num_tasks,
        "hostname": env.hostname,
    }


def job_info(config: DictConfig) -> dict[str, Any]:
    """What :class:`JobInfo` writes for a job composed as ``config`` (Hydra's node included)."""
    hydra_cfg = config.hydra
    return {
        "pid": os.getpid(),
        "ppid": os.getppid(),
        "host": socket.gethostname(),
        "launcher": hydra_cfg.runtime.choices.get("hydra/launcher"),
        "job_num": OmegaConf.select(config, "hydra.job.num"),
        "overrides": list(hydra_cfg.overrides.task),
        "ray": _ray_info(),
        "submitit": _submitit_info(),
        "slurm_job_id": os.environ.get("SLURM_JOB_ID"),
    }


class JobInfo(Callback):
    """A Hydra callback: on each job's start, ``.hydra/job.json`` (see the module's text)."""

    def on_job_start(self, config: DictConfig, *, task_function: TaskFunction, **kwargs: Any):
        out = Path(config.hydra.runtime.output_dir)
        if config.hydra.output_subdir is not None:
            out = out / str(config.hydra.output_subdir)
        info = job_info(config)
        atomic_write_text(out / JOB_INFO, json.dumps(info, indent=2) + "\n")
        log.debug("job %s: %s", info["job_num"], info)
