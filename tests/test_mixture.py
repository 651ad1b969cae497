"""The β-mixture policy (findrl.policies.mixture) and the DAgger collector that runs it."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import Collector

from findrl.corpus.expert_table import ExpertTable
from findrl.modules.qnet import HelQNetwork
from findrl.policies import CorpusExpertPolicy
from findrl.policies.actor import make_actor
from findrl.policies.mixture import MixturePolicy
from findrl.trainers.dagger import DaggerConfig, DaggerTrainer

from .conftest import make_env


class Constant(TensorDictModuleBase):
    in_keys = ["observation"]  # noqa: RUF012 - TensorDictModuleBase reads class attributes
    out_keys = ["action"]  # noqa: RUF012

    def __init__(self, pair: int) -> None:
        super().__init__()
        self.pair = pair

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set("action", torch.full(tensordict.batch_size, self.pair, dtype=torch.long))
        return tensordict


def _td(n: int) -> TensorDict:
    return TensorDict({"observation": torch.zeros(n, 4)}, batch_size=[n])


def _mix(beta: float, seed: int = 0) -> MixturePolicy:
    return MixturePolicy(Constant(3), Constant(5), beta, torch.Generator().manual_seed(seed))


def test_beta_one_is_the_expert_and_beta_zero_the_learner():
    out = _mix(1.0)(_td(500))
    assert (out["action"] == 3).all() and out["expert_acted"].all()
    out = _mix(0.0)(_td(500))
    assert (out["action"] == 5).all() and not out["expert_acted"].any()
    # the expert's label is recorded whoever acts
    assert (out["expert_action"] == 3).all()


def test_beta_half_is_about_half_and_a_seeded_repeat_is_exact():
    a = _mix(0.5, seed=7)(_td(20_000))
    share = a["expert_acted"].float().mean().item()
    assert 0.48 < share < 0.52, share
    assert torch.equal(a["action"], torch.where(a["expert_acted"], 3, 5))
    b = _mix(0.5, seed=7)(_td(20_000))
    assert torch.equal(a["action"], b["action"])
    c = _mix(0.5, seed=8)(_td(20_000))
    assert not torch.equal(a["action"], c["action"])


def test_the_draws_are_one_uniform_a_row_from_the_generator():
    mix = _mix(0.3, seed=11)
    out = mix(_td(64))
    expected = torch.rand(64, generator=torch.Generator().manual_seed(11)) < 0.3
    assert torch.equal(out["expert_acted"], expected)
    assert torch.equal(mix.generator.get_state(), _advanced(11, 64).get_state())


def _advanced(seed: int, n: int) -> torch.Generator:
    g = torch.Generator().manual_seed(seed)
    torch.rand(n, generator=g)
    return g


def test_beta_outside_zero_one_names_the_value():
    with pytest.raises(ValueError, match=r"beta = 1\.5.*\[0, 1\]"):
        _mix(1.5)
    mix = _mix(0.5)
    with pytest.raises(ValueError, match=r"beta = -0\.1"):
        mix.beta = -0.1


@pytest.fixture
def expert_and_env(study_task, study_corpus, study_simulator, study_opening):
    env = make_env(study_task, study_simulator, study_opening, batch=16, max_turns=25, seed=3)
    pairs = env.base_env.pairs
    table = ExpertTable.from_trials(study_corpus, study_task)
    return CorpusExpertPolicy(table, study_task, pairs), env, pairs


@pytest.mark.parametrize("beta", [1.0, 0.0])
def test_a_collector_runs_the_mixture_over_the_batched_env(expert_and_env, beta):
    expert, env, pairs = expert_and_env
    torch.manual_seed(0)
    net = HelQNetwork(30, len(pairs)).eval()
    mix = MixturePolicy(expert, make_actor(net, len(pairs), False), beta, torch.Generator())
    collector = Collector(
        env, mix, frames_per_batch=16 * 10, total_frames=-1, auto_register_policy_transforms=False
    )
    batch = collector.next()
    assert batch.batch_size == torch.Size([16, 10])
    # the labels are the expert's action at every visited state
    labels = expert.label(batch.reshape(-1)).reshape(batch.shape)
    assert torch.equal(batch["expert_action"], labels)
    with torch.no_grad():
        greedy = net(batch["observation"]).argmax(-1)
    assert torch.equal(batch["action"], labels if beta == 1.0 else greedy)
    collector.shutdown()


def _dagger(expert, env, pairs, study_task, tmp_path, seed=0):
    torch.manual_seed(0)
    net = HelQNetwork(30, len(pairs))
    cfg = DaggerConfig(iterations=2, episodes_per_iteration=16, warmup_iteration=1, epochs=1)
    return DaggerTrainer(
        env, net, expert, cfg, tmp_path, task=study_task, pairs=pairs, seed=seed
    )  # fmt: skip


def test_dagger_rollouts_keep_each_rows_first_episode_and_repeat_when_seeded(
    expert_and_env, study_task, study_simulator, study_opening, tmp_path
):
    expert, env, pairs = expert_and_env
    a = _dagger(expert, env, pairs, study_task, tmp_path / "a")
    row = a.rollout(0.5)
    n = a.data_act[-1].shape[0]
    # one episode a row: as many examples as turns played, 1..25 turns each
    assert n == round(row["warmup/avg_turns"] * 16)
    assert 1 <= row["warmup/avg_turns"] <= 25
    env2 = make_env(study_task, study_simulator, study_opening, batch=16, max_turns=25, seed=3)
    b = _dagger(expert, env2, pairs, study_task, tmp_path / "b")
    assert b.rollout(0.5) == row
    assert torch.equal(a.data_obs[-1], b.data_obs[-1])
    assert torch.equal(a.data_act[-1], b.data_act[-1])


def test_building_the_dagger_collector_draws_nothing(expert_and_env, study_task, tmp_path):
    """Its construction resets the env and probes the policy; the streams are put back."""
    expert, env, pairs = expert_and_env
    t = _dagger(expert, env, pairs, study_task, tmp_path)
    before = [t.gen.get_state(), torch.get_rng_state(), env.base_env._rng.get_state()]
    t._collector()
    after = [t.gen.get_state(), torch.get_rng_state(), env.base_env._rng.get_state()]
    assert all(torch.equal(x, y) for x, y in zip(before, after, strict=True))
