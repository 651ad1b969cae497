# hydra/callbacks=job_info: each job writes .hydra/job.json (its pid, host, launcher and the
# Ray / submitit / Slurm ids of the worker it ran in); findrl/utils/job_info.py.
job_info:
  _target_: findrl.utils.job_info.JobInfo
