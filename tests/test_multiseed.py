"""trainer.seeds=N (findrl.trainers.multiseed): N seeds of the DQN stage at once."""

from __future__ import annotations

import copy
import json

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torch.func import functional_call, stack_module_state

from findrl.evaluation import evaluate_policy
from findrl.modules.qnet import HelQNetwork, HelQNetworkConfig, load_qnet
from findrl.trainers.dqn import BufferConfig, DqnConfig, make_actor
from findrl.trainers.multiseed import (
    MultiSeedDqnTrainer,
    StackedQNetwork,
    StackedReplayBuffer,
    clip_grad_norm_per_seed,
    double_dqn_loss,
)

from .conftest import make_env
from .test_agent import learning_failures

OBS, ACTIONS = 30, 19


def _nets(n: int, dropout: float = 0.1) -> list[HelQNetwork]:
    out = []
    for s in range(n):
        torch.manual_seed(s)
        out.append(HelQNetwork(OBS, ACTIONS, HelQNetworkConfig(dropout=dropout)))
    return out


def _batch(n: int, m: int, masked: bool = False) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(7)
    b = {
        "observation": torch.randn(n, m, OBS, generator=g),
        "action": torch.randint(ACTIONS, (n, m), generator=g),
        "next_observation": torch.randn(n, m, OBS, generator=g),
        "next_reward": torch.randn(n, m, 1, generator=g),
        "next_terminated": torch.rand(n, m, 1, generator=g) < 0.3,
    }
    if masked:
        mask = torch.rand(n, m, ACTIONS, generator=g) < 0.5
        mask[..., 0] = True
        b["next_action_mask"] = mask
    return b


def test_stacked_network_is_each_network_and_the_vmap_of_them():
    nets = [n.eval() for n in _nets(3)]
    stacked = StackedQNetwork(nets).eval()
    x = torch.randn(3, 8, OBS)
    y = stacked(x)
    for i, net in enumerate(nets):
        assert torch.allclose(y[i], net(x[i]), atol=1e-6)
        back = stacked.network(i)
        want = net.state_dict()
        assert all(torch.equal(v, want[k]) for k, v in back.state_dict().items())
    params, buffers = stack_module_state(nets)
    base = copy.deepcopy(nets[0]).to("meta")

    def one(p, b, xi):
        return functional_call(base, (p, b), (xi,))

    assert torch.allclose(torch.vmap(one)(params, buffers, x), y, atol=1e-6)


@pytest.mark.parametrize("masked", [False, True])
def test_stacked_update_is_n_single_runs_updates(masked):
    """The loss is TorchRL's DQNLoss (l2, double DQN, delayed target) of each seed, the clip is
    each seed's clip_grad_norm_, and one Adam over the stacked tensors is N Adams: three
    updates of the stacked networks give what three updates of each single network give."""
    from torchrl.objectives import DQNLoss

    n, m, lr, max_norm = 3, 32, 1e-2, 0.5  # a small max norm: the clip acts
    nets = _nets(n, dropout=0.0)
    stacked = StackedQNetwork(nets)
    target = copy.deepcopy(stacked).requires_grad_(False)
    opt = torch.optim.Adam(stacked.parameters(), lr=lr)
    singles = []
    for net in nets:
        actor = make_actor(net, ACTIONS, masked)
        loss = DQNLoss(actor, loss_function="l2", delay_value=True, double_dqn=True)
        loss.make_value_estimator(gamma=0.9)
        singles.append((loss, torch.optim.Adam(loss.parameters(), lr=lr)))
    for step in range(3):
        b = _batch(n, m, masked)
        b["observation"] += step
        stacked.train()
        losses = double_dqn_loss(stacked, target, b, 0.9)
        opt.zero_grad()
        losses.sum().backward()
        clip_grad_norm_per_seed(list(stacked.parameters()), max_norm)
        opt.step()
        for i, (loss, o) in enumerate(singles):
            nxt = {
                "observation": b["next_observation"][i],
                "reward": b["next_reward"][i],
                "terminated": b["next_terminated"][i],
                "done": b["next_terminated"][i],
            }
            td = {"observation": b["observation"][i], "action": b["action"][i]}
            if masked:
                nxt["action_mask"] = b["next_action_mask"][i]
                td["action_mask"] = torch.ones(m, ACTIONS, dtype=torch.bool)
            value = loss(TensorDict({**td, "next": nxt}, batch_size=[m]))["loss"]
            assert torch.allclose(value, losses[i], rtol=1e-5), (step, i)
            o.zero_grad()
            value.backward()
            nn.utils.clip_grad_norm_(loss.parameters(), max_norm)
            o.step()
    for i, net in enumerate(nets):
        got = stacked.network(i).state_dict()
        for k, v in net.state_dict().items():
            assert torch.allclose(got[k], v, atol=1e-6), (i, k)


def test_stacked_buffer_is_a_fifo_per_seed():
    rb = StackedReplayBuffer(2, 5, 4)
    for t in range(3):  # 3 steps of 2 rows: 6 > 5, the first goes
        v = torch.tensor([[10 * t, 10 * t + 1], [100 + 10 * t, 101 + 10 * t]])
        rb.extend({"x": v})
    assert len(rb) == 5
    assert sorted(rb.data["x"][0].tolist()) == [1, 10, 11, 20, 21]
    assert sorted(rb.data["x"][1].tolist()) == [101, 110, 111, 120, 121]
    s = rb.sample()["x"]
    assert s.shape == (2, 4) and (s[0] < 100).all() and (s[1] >= 100).all()


@pytest.fixture
def multi(tmp_path, study_task, study_simulator, study_opening):
    pairs = list(study_task.hel_pairs)

    def make(seeds, episodes, tag, evaluate=False):
        n = len(seeds)
        env = make_env(study_task, study_simulator, study_opening, batch=64 * n, seed=seeds[0])
        nets = []
        for s in seeds:
            torch.manual_seed(s)
            nets.append(HelQNetwork(OBS, len(pairs)))
        evaluates = None
        if evaluate:
            eval_env = make_env(study_task, study_simulator, study_opening, batch=500, seed=11)

            def ev(net):
                actor = make_actor(net.eval(), len(pairs), False)
                return evaluate_policy(eval_env, actor, 500, 20, seed=11, n_resamples=0).to_dict()

            evaluates = [ev] * n
        cfg = DqnConfig(
            episodes=episodes,
            eval_every=300,
            log_every=100,
            eps_decay_episodes=600,
            learning_starts=500,
        )
        trainer = MultiSeedDqnTrainer(
            env,
            nets,
            cfg,
            BufferConfig(size=20_000),
            [tmp_path / tag / str(s) for s in seeds],
            seeds=seeds,
            task=study_task,
            pairs=pairs,
            masked=False,
            evaluates=evaluates,
            tensorboard=False,
        )
        torch.manual_seed(seeds[0] * 1000 + 2)
        return trainer

    return make


@pytest.mark.slow  # about 35 s on 2 idle cores (3 x 1,200 episodes, 15 evaluations)
def test_every_seed_learns_past_the_single_runs_threshold_and_the_seeds_differ(
    multi, study_task, study_simulator, study_opening
):
    """The single-seed learning test's run (1,200 episodes, 64 envs, the same config), for
    three seeds at once: each seed's best.pt passes the same criterion."""
    trainer = multi([0, 1, 2], 1200, "learn", evaluate=True)
    bests = trainer.run()
    pairs = list(study_task.hel_pairs)
    env = make_env(study_task, study_simulator, study_opening, batch=500, seed=11)
    finals = []
    for slot, best in zip(trainer.slots, bests, strict=True):
        net, meta = load_qnet(best, pairs, study_task.name, OBS)
        res = evaluate_policy(env, make_actor(net.eval(), len(pairs), False), 500, 20, seed=12)
        assert learning_failures(res) == [], (slot.seed, res)
        assert slot.episodes >= 1200 and meta["episodes"] >= 300
        for name in ("dqn.csv", "final.pt", "best.pt"):
            assert (slot.out_dir / name).exists(), name
        assert (slot.out_dir.parent / "dqn_seeds.png").exists()
        finals.append(torch.load(slot.out_dir / "final.pt", weights_only=True)["state_dict"])
    for a, b in [(0, 1), (0, 2), (1, 2)]:
        assert not torch.equal(finals[a]["net.0.weight"], finals[b]["net.0.weight"])
    assert all(c >= 1200 for c in trainer.episodes.tolist())


def test_a_seeded_multi_seed_run_repeats(multi):
    a = multi([3, 4], 200, "a")
    a.run()
    b = multi([3, 4], 200, "b")
    b.run()
    sa, sb = a.net.state_dict(), b.net.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert a.episodes.tolist() == b.episodes.tolist() and a.updates == b.updates
    for sa_, sb_ in zip(a.slots, b.slots, strict=True):
        fa = torch.load(sa_.out_dir / "final.pt", weights_only=True)["state_dict"]
        fb = torch.load(sb_.out_dir / "final.pt", weights_only=True)["state_dict"]
        assert all(torch.equal(fa[k], fb[k]) for k in fa)


def test_seeds_is_checked_at_compose_time():
    from findrl.cli.entry import ConfigError, validate_config
    from findrl.config import compose

    with pytest.raises(ValueError, match=r"trainer\.seeds = 0: expected >= 1"):
        validate_config(compose(["trainer.seeds=0"]))
    with pytest.raises(ConfigError, match=r"trainer\.seeds = 4: agent\.kind = ppo: expected dqn"):
        validate_config(compose(["trainer.seeds=4", "agent=ppo"]))
    with pytest.raises(ConfigError, match=r"agent\.dqn\.schedule = paper: expected online"):
        validate_config(compose(["trainer.seeds=2", "agent.dqn.schedule=paper"]))
    with pytest.raises(ConfigError, match=r"buffer\.sampler = without_replacement"):
        validate_config(compose(["trainer.seeds=2", "buffer.sampler=without_replacement"]))
    with pytest.raises(ConfigError, match=r"agent\.dqn\.update = analytic: expected one of fused"):
        validate_config(compose(["trainer.seeds=2", "agent.dqn.update=analytic"]))
    validate_config(compose(["trainer.seeds=16"]))
    validate_config(compose(["trainer.seeds=2", "agent.dqn.update=torchrl"]))


@pytest.mark.slow  # about 25 s: corpus, simulator, 2 seeds, the cross-evaluation
def test_the_pipeline_writes_a_folder_per_seed_that_the_report_reads(tmp_path):
    from findrl.cli.report import find_results, group_runs, read_run
    from findrl.config import compose
    from findrl.experiment.multiseed import run_multiseed

    cfg = compose(
        [
            "seed=5",
            "trainer.seeds=2",
            "agent.warm_start=false",
            "agent.dqn.episodes=120",
            "agent.dqn.learning_starts=64",
            "agent.dqn.eval_every=60",
            "agent.dqn.log_every=60",
            "env.batch_size=16",
            "trainer.eval_episodes=40",
            "trainer.eval_participants=[corpus,terse]",
            "trainer.tensorboard=false",
        ]
    )
    run_multiseed(cfg, tmp_path)
    runs = [read_run(p) for p in find_results([tmp_path])]
    assert sorted(r.seed for r in runs) == [5, 6]
    (group,) = group_runs(runs)
    assert group.seeds == [5, 6]
    for s in (5, 6):
        folder = tmp_path / f"seed_{s}"
        for name in ("best.pt", "final.pt", "results.json", "results.md", "dqn.csv"):
            assert (folder / name).exists(), (s, name)
        data = json.loads((folder / "results.json").read_text())
        assert data["config"]["seed"] == s and data["config"]["trainer"]["seeds"] == 2
        # the world is the first seed's: its seeds are pinned, not interpolated from seed
        assert data["config"]["corpus"]["seed"] == 5
        assert data["config_unresolved"]["corpus"]["seed"] == 5
        assert set(data["participants"]) >= {"corpus", "terse"}


def test_batched_evaluation_is_evaluate_policy_per_seed(study_task, study_simulator, study_opening):
    """With one seed, the batched evaluation is evaluate_policy of that seed's greedy actor on
    the same env (the same episodes kept); with three, each seed gets its own episodes."""
    from findrl.experiment.multiseed import BatchedEvaluation

    pairs = list(study_task.hel_pairs)
    nets = [n.eval() for n in _nets(3)]
    env = make_env(study_task, study_simulator, study_opening, batch=40, seed=9)
    (one,) = BatchedEvaluation(env, 1, 70, 20, seed=9)([nets[0]], masked=False)
    want = evaluate_policy(
        env, make_actor(nets[0], len(pairs), False), 70, 20, seed=9, n_resamples=0
    ).to_dict()
    assert one == want
    env3 = make_env(study_task, study_simulator, study_opening, batch=3 * 40, seed=9)
    three = BatchedEvaluation(env3, 3, 70, 20, seed=9)(nets, masked=False)
    assert len(three) == 3 and three[0] != three[1]


def test_one_seed_repeats_the_single_run_up_to_rounding(
    tmp_path, study_task, study_simulator, study_opening
):
    """N = 1 draws what DqnTrainer draws, in its order (ε-greedy, minibatches, dropout), so the
    same episodes, steps and updates; the weights differ only by float rounding (batched
    matmuls against nn.Linear's)."""
    from findrl.trainers.dqn import DqnTrainer

    pairs = list(study_task.hel_pairs)
    cfg = DqnConfig(episodes=150, eval_every=10**6, eps_decay_episodes=600, learning_starts=500)

    def env():
        return make_env(study_task, study_simulator, study_opening, batch=64, seed=2)

    torch.manual_seed(2)
    single = DqnTrainer(
        env(), HelQNetwork(OBS, len(pairs)), cfg, BufferConfig(size=20_000), tmp_path / "a",
        task=study_task, pairs=pairs, masked=False, tensorboard=False,
    )  # fmt: skip
    single.run()
    torch.manual_seed(2)
    multi = MultiSeedDqnTrainer(
        env(), [HelQNetwork(OBS, len(pairs))], cfg, BufferConfig(size=20_000), [tmp_path / "b"],
        seeds=[2], task=study_task, pairs=pairs, masked=False, tensorboard=False,
    )  # fmt: skip
    multi.run()
    assert multi.episodes.tolist() == [single.episodes] and multi.steps == single.steps
    assert multi.updates == single.updates > 50
    want = single.net.state_dict()
    for k, v in multi.net.network(0).state_dict().items():
        assert torch.allclose(v, want[k], atol=1e-3), k


def test_eval_at_start_evaluates_each_seeds_starting_network(multi):
    trainer = multi([0, 1], 100, "start", evaluate=True)
    trainer.cfg.eval_at_start = True
    starts = [copy.deepcopy(trainer.net.network(i)) for i in range(2)]
    trainer.run()
    for slot, net in zip(trainer.slots, starts, strict=True):
        first = slot.metrics.rows[0]
        assert first["step"] == 0.0  # before any step
        assert first == {"step": 0.0, **slot.evaluate(net)}  # the starting network's figures
