"""Scale-out: ``python -m findrl.train -m`` through Ray and through submitit, on real engines.

The slow tests run a two-seed multirun of a tiny but real training run (corpus, simulator,
DAgger, DQN, evaluation) through each launcher and check that

* each job ran in the engine's own worker process (``hydra/callbacks=job_info`` writes
  ``.hydra/job.json`` from the process that ran the job: its pid, Ray's runtime context or
  submitit's job environment), not in the driver,
* each results.json equals the one of the same seed run by Hydra's basic launcher in one
  process (seeded determinism), timings aside.

The Ray test starts a local Ray cluster itself (2 CPUs, on the loopback address) and joins the
multirun to it. Each skips when its launcher plugin is not installed: ``pip install -e
'.[ray]'`` (in a venv of its own: Ray's launcher pins cloudpickle<3) or ``pip install -e
'.[slurm]'``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from findrl.paths import CONF_DIR
from findrl.utils.job_info import JOB_INFO

#: A real training run (corpus → simulator → DAgger → DQN → evaluation) in a few seconds of
#: CPU: 30 trials, 3 simulator epochs, 2 DAgger iterations of 8 episodes, 128 DQN episodes,
#: 64 evaluation episodes against the neural simulator only.
TINY = [
    "+experiment=dqn_warm",
    "corpus.n_trials=30",
    "simulator.trainer.max_epochs=3",
    "agent.dagger.iterations=2",
    "agent.dagger.warmup_iteration=1",
    "agent.dagger.episodes_per_iteration=8",
    "agent.dagger.epochs=2",
    "agent.dqn.episodes=128",
    "agent.dqn.eval_every=64",
    "agent.dqn.learning_starts=64",
    "agent.dqn.eps_decay_episodes=64",
    "trainer.eval_episodes=64",
    "trainer.eval_participants=corpus",
    "trainer.tensorboard=false",
    "trainer.threads=1",
]
SEEDS = (0, 1)

#: Ray binds its node to this machine's first non-loopback address unless told it is a
#: single-machine cluster; this keeps the test's cluster on 127.0.0.1.
RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


HAS_RAY = _installed("hydra_plugins.hydra_ray_launcher") and _installed("ray")
HAS_SUBMITIT = _installed("hydra_plugins.hydra_submitit_launcher") and _installed("submitit")
NO_RAY = "hydra-ray-launcher is not installed (pip install -e '.[ray]', in a venv of its own)"
NO_SUBMITIT = "hydra-submitit-launcher is not installed (pip install -e '.[slurm]')"


def _multirun(sweep: Path, *overrides: str, timeout: int = 900) -> tuple[int, str]:
    """``python -m findrl.train -m`` two seeds of TINY into ``sweep``: the driver's pid and
    its output."""
    cmd = [
        sys.executable,
        "-m",
        "findrl.train",
        "-m",
        *overrides,
        "hydra/callbacks=job_info",
        *TINY,
        "seed=" + ",".join(map(str, SEEDS)),
        f"hydra.sweep.dir={sweep}",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"{' '.join(cmd)} ran past {timeout} s:\n{out[-4000:]}")
    assert proc.returncode == 0, out[-4000:]
    return proc.pid, out


def _results(job: Path) -> dict:
    """A job's results.json without its timings (the only part that may differ)."""
    data = json.loads((job / "results.json").read_text())
    data.pop("timings_s")
    return data


def _job_info(job: Path) -> dict:
    return json.loads((job / ".hydra" / JOB_INFO).read_text())


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> Path:
    """The two seeds through Hydra's basic launcher: one after the other, in the driver."""
    sweep = tmp_path_factory.mktemp("local") / "multirun"
    driver, _ = _multirun(sweep)
    for seed in SEEDS:
        info = _job_info(sweep / str(seed))
        assert info["pid"] == driver and info["ray"] is None and info["submitit"] is None
    return sweep


@pytest.fixture(scope="module")
def ray_cluster():
    """A local Ray cluster of 2 CPUs started here, shut down after; its runtime context."""
    old = os.environ.get(RAY_LOOPBACK_ENV)
    os.environ[RAY_LOOPBACK_ENV] = "0"  # read when ray is first imported
    ray = pytest.importorskip("ray", reason=NO_RAY)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray.get_runtime_context()
    finally:
        ray.shutdown()
        if old is None:
            os.environ.pop(RAY_LOOPBACK_ENV, None)
        else:
            os.environ[RAY_LOOPBACK_ENV] = old


@pytest.mark.slow
@pytest.mark.skipif(not HAS_RAY, reason=NO_RAY)
def test_ray_multirun_runs_each_seed_in_a_ray_worker(ray_cluster, local_sweep, tmp_path):
    assert ray_cluster.gcs_address.startswith("127.0.0.1:")
    sweep = tmp_path / "multirun"
    driver, output = _multirun(
        sweep, "hydra/launcher=ray", f"hydra.launcher.ray.init.address={ray_cluster.gcs_address}"
    )
    assert "Ray Launcher is launching 2 jobs" in output
    pids = set()
    for seed in SEEDS:
        job = sweep / str(seed)
        info = _job_info(job)
        assert info["launcher"] == "ray" and f"seed={seed}" in info["overrides"]
        # a task of the multirun's own Ray job, on the node of the cluster started above
        assert info["ray"] is not None, info
        assert info["ray"]["node_id"] == ray_cluster.get_node_id()
        assert info["ray"]["job_id"] != ray_cluster.get_job_id()
        assert info["pid"] not in (driver, os.getpid())
        pids.add(info["pid"])
        assert _results(job) == _results(local_sweep / str(seed)), f"seed {seed}"
    # two workers at once (one CPU each on the 2-CPU cluster)
    assert len(pids) == 2
    # the seeds differ: equality above is not that of two identical runs
    assert _results(sweep / "0")["results"] != _results(sweep / "1")["results"]


@pytest.mark.slow
@pytest.mark.skipif(not HAS_SUBMITIT, reason=NO_SUBMITIT)
def test_submitit_local_multirun_runs_each_seed_as_a_submitit_job(local_sweep, tmp_path):
    sweep = tmp_path / "multirun"
    driver, _ = _multirun(sweep, "hydra/launcher=submitit_local")
    job_ids = set()
    for seed in SEEDS:
        job = sweep / str(seed)
        info = _job_info(job)
        assert info["launcher"] == "submitit_local" and f"seed={seed}" in info["overrides"]
        assert info["submitit"] is not None, info
        assert info["pid"] != driver
        job_ids.add(info["submitit"]["job_id"])
        # submitit's own record of the job: its folder under the sweep
        assert (sweep / ".submitit" / info["submitit"]["job_id"]).is_dir()
        assert _results(job) == _results(local_sweep / str(seed)), f"seed {seed}"
    assert len(job_ids) == 2


# --- the launcher configs compose (fast: no job is launched) -------------------------------


@pytest.fixture
def hydra_compose():
    """Hydra's own config composed from conf/ (no primary config: only the hydra node)."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        yield lambda *o: compose(None, overrides=list(o), return_hydra_config=True)
    GlobalHydra.instance().clear()


def test_ray_launcher_config_composes_without_the_plugin(hydra_compose):
    """conf/hydra/launcher/ray.yaml once named the plugin's `ray` config in its defaults,
    i.e. itself: Hydra recursed until RecursionError."""
    launcher = hydra_compose("hydra/launcher=ray").hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher"
    assert launcher.ray.init.address is None
    assert launcher.ray.init.object_store_memory is None
    assert launcher.ray.remote.num_cpus == 1


@pytest.mark.skipif(not HAS_SUBMITIT, reason=NO_SUBMITIT)
@pytest.mark.parametrize(
    ("choice", "target"),
    [("slurm", "SlurmLauncher"), ("submitit_local", "LocalLauncher")],
)
def test_submitit_launcher_configs_compose(hydra_compose, choice, target):
    launcher = hydra_compose(f"hydra/launcher={choice}").hydra.launcher
    assert launcher._target_.endswith(f"submitit_launcher.{target}")
    assert str(launcher.submitit_folder).endswith(".submitit/%j")


def test_job_info_callback_composes(hydra_compose):
    cfg = hydra_compose("hydra/callbacks=job_info")
    assert cfg.hydra.callbacks.job_info._target_ == "findrl.utils.job_info.JobInfo"
