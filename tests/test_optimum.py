"""The reference optimum (findrl.evaluation.optimum) on a tiny task: 2 locations, 2 objects."""

from __future__ import annotations

import math

import pytest
import torch
import yaml
from tensordict import TensorDict

from findrl.envs.find_env import Col
from findrl.evaluation import evaluate_policy
from findrl.evaluation.optimum import (
    UNREAD_COLS,
    OptimumConfig,
    _Expander,
    _model,
    _return_bounds,
    lumped,
    optimal_value,
    solve,
    start_states,
)
from findrl.paths import CONF_DIR
from findrl.task import task_from_dict
from tests.conftest import make_env


@pytest.fixture(scope="module")
def tiny():
    """find_study cut to a drawer and a shelf, a red cup and a green ball, with a simulator
    trained on its own synthetic corpus (a few seconds)."""
    from findrl.corpus.expert_table import ExpertTable
    from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
    from findrl.envs import EldOpening
    from findrl.trainers import SimulatorTrainer

    raw = yaml.safe_load((CONF_DIR / "task" / "find_study.yaml").read_text())
    raw["name"] = "tiny"
    raw["locations"] = raw["locations"][:2]
    raw["objects"] = [{"kind": "cup", "colour": "red"}, {"kind": "ball", "colour": "green"}]
    task = task_from_dict(raw)
    trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=60, seed=0))
    trainer = SimulatorTrainer(task, trials)
    trainer.fit()
    opening = EldOpening.from_trials(trials, task)
    return task, trainer.model, opening, ExpertTable.from_trials(trials, task)


def _env(tiny, *, batch=64, mode="argmax", p=0.25, max_turns=4, seed=0):
    task, sim, opening, _ = tiny
    env = make_env(task, sim, opening, batch=batch, p=p, max_turns=max_turns, seed=seed)
    env.base_env.cfg.simulator_mode = mode
    return env


def _some_states(env, n_steps: int = 2) -> torch.Tensor:
    """Start states and the states a few random moves later (allowed moves only)."""
    gen = torch.Generator().manual_seed(0)
    td = env.reset()
    out = [td["state"]]
    for _ in range(n_steps):
        mask = td["action_mask"].float()
        td["action"] = torch.multinomial(mask, 1, generator=gen).squeeze(1)
        td = env.step(td)["next"]
        out.append(td["state"][~td["done"].squeeze(1)])
    return torch.unique(torch.cat(out), dim=0)


@pytest.mark.parametrize("mode", ["argmax", "sample"])
def test_enumerated_outcomes_match_the_env_s_own_draws(tiny, mode):
    """Every (state, allowed pair): the enumerated next states, rewards and ends, with their
    probabilities, are what the env's seeded step draws (3,000 draws each); in sample mode
    the answers below eps = 1e-3 are left out, and the env draws them no more often than the
    mass the enumeration says it left out."""
    env = _env(tiny, batch=16, mode=mode)
    states = _some_states(env)[:3]
    model = _model(env)
    allowed = model.base.observe(states)["action_mask"]
    xs, pairs = allowed.nonzero(as_tuple=True)
    res = _Expander(model, OptimumConfig(eps=1e-3)).expand(states[xs], pairs)
    assert torch.allclose(
        torch.zeros(xs.numel()).index_add_(0, res["x"], res["p"]) + res["pruned"],
        torch.ones(xs.numel()),
        atol=1e-5,
    )
    n = 3000
    big = make_env(*tiny[:3], batch=xs.numel() * n, p=0.25, max_turns=4, seed=1)
    big.base_env.cfg.simulator_mode = mode
    rows = states[xs].repeat_interleave(n, 0)
    td = TensorDict(dict(big.base_env.observe(rows), state=rows), batch_size=[rows.shape[0]])
    big.reset()
    nxt = big.step(td.set("action", pairs.repeat_interleave(n)))["next"]
    # one integer per outcome: (row, next state, reward, done) -> its index among the distinct
    key = torch.cat(
        [
            torch.arange(xs.numel()).repeat_interleave(n).unsqueeze(1),
            nxt["state"].long(),
            nxt["reward"].long(),
            nxt["done"].long(),
        ],
        1,
    )
    ekey = torch.cat(
        [
            res["x"].unsqueeze(1),
            res["state"].long(),
            res["reward"].long().unsqueeze(1),
            res["done"].long().unsqueeze(1),
        ],
        1,
    )
    both, inv = torch.unique(torch.cat([ekey, key]), dim=0, return_inverse=True)
    p_enum = torch.zeros(both.shape[0], dtype=torch.float64).index_add_(
        0, inv[: ekey.shape[0]], res["p"].double()
    )
    freq = torch.zeros(both.shape[0], dtype=torch.float64).index_add_(
        0, inv[ekey.shape[0] :], torch.full((key.shape[0],), 1.0 / n, dtype=torch.float64)
    )
    tol = 5 * (p_enum * (1 - p_enum) / n).sqrt() + 2e-3
    known = p_enum > 0
    assert bool(((freq - p_enum).abs() <= tol)[known].all())
    # what the env drew that the enumeration left out: at most the pruned mass (per row)
    row = both[:, 0]
    unseen = torch.zeros(xs.numel(), dtype=torch.float64).index_add_(0, row[~known], freq[~known])
    assert bool((unseen <= res["pruned"].double() + 5 * math.sqrt(1 / n) + 2e-3).all())
    if mode == "argmax":
        assert not bool(res["pruned"].any()) and not bool((~known).any())


def test_unread_columns_do_not_change_a_step(tiny):
    """The columns the solver merges states over (UNREAD_COLS) are read by no step."""
    env = _env(tiny, mode="sample")
    states = _some_states(env)[:2]
    model = _model(env)
    changed = states.clone()
    changed[:, list(UNREAD_COLS)] = 1 - changed[:, list(UNREAD_COLS)].clamp(0, 1)
    changed[:, Col.LAST_HEL] = 3
    pairs = torch.arange(model.base.n_pairs)
    outs = []
    for s in (states, changed):
        res = _Expander(model, OptimumConfig(eps=1e-3)).expand(
            s.repeat_interleave(pairs.numel(), 0), pairs.repeat(s.shape[0])
        )
        key = torch.cat(
            [
                res["x"].unsqueeze(1),
                lumped(res["state"]).long(),
                res["reward"].long().unsqueeze(1),
                res["done"].long().unsqueeze(1),
            ],
            1,
        )
        uniq, inv = torch.unique(key, dim=0, return_inverse=True)
        p = torch.zeros(uniq.shape[0], dtype=torch.float64).index_add_(0, inv, res["p"].double())
        outs.append((uniq, p, res["pruned"]))
    assert torch.equal(outs[0][0], outs[1][0])
    assert torch.allclose(outs[0][1], outs[1][1], atol=1e-6)
    assert torch.allclose(outs[0][2], outs[1][2], atol=1e-6)


def _brute_force(env, starts: torch.Tensor, eps: float = 0.0) -> torch.Tensor:
    """Expectimax over the whole tree of every allowed move and every answer kept (a pruned
    answer counts the least return it could have), no state merged."""
    model = _model(env)
    ex = _Expander(model, OptimumConfig(eps=eps))
    M = model.base.cfg.max_turns
    levels = []
    nodes = starts
    while nodes.shape[0]:
        allowed = model.base.observe(nodes)["action_mask"]
        xs, pairs = allowed.nonzero(as_tuple=True)
        res = ex.expand(nodes[xs], pairs)
        live = ~res["done"]
        levels.append((nodes.shape[0], xs, res, live))
        nodes = res["state"][live]
    v_next = torch.zeros(0)
    for depth in range(len(levels) - 1, -1, -1):
        n, xs, res, live = levels[depth]
        child = torch.zeros(res["x"].numel())
        child[live] = v_next
        q = torch.zeros(xs.numel()).index_add_(0, res["x"], res["p"] * (res["reward"] + child))
        q += res["pruned"] * _return_bounds(model.base, torch.tensor([M - depth]))[0]
        v_next = torch.full((n,), -torch.inf).scatter_reduce_(0, xs, q, "amax")
    return v_next


def test_dp_equals_brute_force_enumeration(tiny):
    env = _env(tiny, mode="argmax", max_turns=3)
    starts = start_states(env, 8, seed=5)
    sol = solve(env, starts)
    lo, hi = sol.start_values()
    assert torch.equal(lo, hi) and not sol.cut
    assert torch.allclose(lo, _brute_force(env, starts), atol=1e-5)
    # sample mode, two turns, answers below 0.05 pruned (bounded the same way in both)
    env = _env(tiny, mode="sample", max_turns=2)
    starts = start_states(env, 3, seed=5)
    lo, _ = solve(env, starts, OptimumConfig(eps=0.05)).start_values()
    assert torch.allclose(lo, _brute_force(env, starts, eps=0.05), atol=1e-4)


def test_coarser_cuts_give_wider_bounds_around_the_finer_ones(tiny):
    """The exact argmax value lies in its frontier's bounds; in sample mode, the bounds of a
    coarser pruning or a shorter horizon contain those of a finer one."""
    env = _env(tiny, mode="argmax", max_turns=4)
    starts = start_states(env, 8, seed=2)
    exact, _ = solve(env, starts).start_values()
    lo, hi = solve(env, starts, OptimumConfig(horizon=1)).start_values()
    assert bool((lo <= exact + 1e-5).all() and (exact <= hi + 1e-5).all())
    assert bool((hi - lo).max() > 0.01)
    env = _env(tiny, mode="sample", max_turns=2)
    starts = start_states(env, 4, seed=2)
    fine_lo, fine_hi = solve(env, starts, OptimumConfig(eps=0.01)).start_values()
    for cfg in (OptimumConfig(eps=0.1), OptimumConfig(eps=0.01, horizon=1)):
        sol = solve(env, starts, cfg)
        lo, hi = sol.start_values()
        assert sol.cut
        assert bool((lo <= fine_lo + 1e-5).all() and (fine_hi <= hi + 1e-5).all())
        assert bool((hi - lo).sum() > (fine_hi - fine_lo).sum() + 0.01)


def test_the_dp_policy_earns_its_value_in_the_env(tiny):
    """Played in the env itself (its own draws), the DP's moves earn V* on average."""
    env = _env(tiny, batch=512, mode="argmax", max_turns=4, seed=0)
    starts = start_states(env, 512, seed=11)
    sol = solve(env, starts)
    assert sol.exact
    env.set_seed(11)
    td = env.reset()
    assert torch.equal(td["state"], starts)
    ret = torch.zeros(512)
    alive = torch.ones(512, dtype=torch.bool)
    for _ in range(4):
        pair = sol.best_pair(td["state"])
        assert bool((pair[alive] >= 0).all()), "a reached state is missing from the solution"
        td["action"] = pair.clamp_min(0)
        td = env.step(td)["next"]
        ret += td["reward"].squeeze(1) * alive
        alive &= ~td["done"].squeeze(1)
    assert not alive.any()
    value = sol.mean_value()[0]
    se = ret.std().item() / math.sqrt(512)
    assert abs(ret.mean().item() - value) < 4 * se + 1e-3


def test_the_optimum_bounds_every_policy(tiny):
    from findrl.policies.hbatn import HbatnPolicy
    from findrl.policies.scripted import CorpusExpertPolicy, RandomPolicy

    task, _, _, table = tiny
    env = _env(tiny, batch=256, mode="argmax", max_turns=6)
    est = optimal_value(env, 96, seed=3, horizons=(4, 6))
    assert est.exact
    opt_hi = est.ci95()[1]
    pairs = list(task.hel_pairs)
    policies = {
        "hbatn": HbatnPolicy(task, pairs),
        "expert": CorpusExpertPolicy(table, task, pairs),
        "random": RandomPolicy(len(pairs), seed=0),
    }
    for name, policy in policies.items():
        res = evaluate_policy(env, policy, 256, 6, seed=3)
        assert res.avg_return <= opt_hi, (name, res.avg_return, est.mean())
    # the optimum is a real optimum: it beats the random policy by far
    assert est.mean()[0] > evaluate_policy(env, policies["random"], 256, 6, seed=3).avg_return


def test_bad_settings_are_refused(tiny):
    with pytest.raises(ValueError, match=r"optimum\.eps = 1\.5: expected a probability"):
        OptimumConfig(eps=1.5)
    with pytest.raises(ValueError, match=r"optimum\.chunk = 0: expected >= 1"):
        OptimumConfig(chunk=0)
    with pytest.raises(ValueError, match=r"optimum\.horizon = 0: expected >= 1 or None"):
        OptimumConfig(horizon=0)
    task, sim, opening, _ = tiny
    env = make_env(task, sim, opening, batch=4)
    env.transform[1].z = 1.0
    with pytest.raises(ValueError, match=r"preconditions\.z = 1\.0: the optimum leaves out"):
        solve(env, start_states(env, 2, seed=0))
    with pytest.raises(ValueError, match=r"n = 0: expected at least 1 start state"):
        start_states(env, 0, seed=0)


# -- the hindsight bound (sample mode) ---------------------------------------------------------
def _outcome_freq(x: torch.Tensor, nxt: TensorDict) -> dict[tuple, float]:
    """(row, next state, reward, done) -> its frequency among the draws of each row."""
    key = torch.cat(
        [x.unsqueeze(1), nxt["state"].long(), nxt["reward"].long(), nxt["done"].long()], 1
    )
    uniq, counts = torch.unique(key, dim=0, return_counts=True)
    n = x.numel() / (int(x.max()) + 1)
    return {tuple(k.tolist()): c.item() / n for k, c in zip(uniq, counts, strict=True)}


def _persona_env(tiny, who: str, batch: int, seed: int):
    """The tiny task's env with persona ``who`` as ELD (error 0.25, penalty, 4 turns)."""
    from findrl.envs import FindEnvConfig
    from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
    from findrl.participants import persona

    task, sim, opening, _ = tiny
    cfg = FindEnvConfig(batch_size=batch, max_turns=4)
    err, pre = ErrorConfig(p_ot=0.25, p_l=0.25), PreconditionConfig(mode="penalty")
    return build_env(task, sim, opening, cfg, err, pre, None, seed=seed, participant=persona(who))


@pytest.mark.parametrize(
    ("mode", "who"), [("argmax", None), ("sample", None), ("sample", "changes_mind")]
)
def test_common_draws_give_a_step_the_env_s_own_law(tiny, mode, who):
    """A step whose uniforms come from the hindsight bound's table (one row of uniforms per
    episode and turn) draws each outcome as often as the env's own step does (the simulator's
    answers, or a persona's user model's)."""
    from findrl.envs.find_env import MISHEAR
    from findrl.evaluation.optimum import _CommonDraws

    env = _env(tiny, batch=16, mode=mode) if who is None else _persona_env(tiny, who, 16, 0)
    states = _some_states(env)[:3]
    model = _model(env)
    allowed = model.base.observe(states)["action_mask"]
    xs, pairs = allowed.nonzero(as_tuple=True)
    n = 2000
    rows = states[xs].repeat_interleave(n, 0)
    x = torch.arange(xs.numel()).repeat_interleave(n)
    if who is None:
        big = make_env(*tiny[:3], batch=rows.shape[0], p=0.25, max_turns=4, seed=1)
    else:
        big = _persona_env(tiny, who, rows.shape[0], 1)
    big.base_env.cfg.simulator_mode = mode
    base = big.base_env

    def step(common: bool) -> TensorDict:
        td = TensorDict(
            {"state": rows.clone(), "action": pairs.repeat_interleave(n)},
            batch_size=[rows.shape[0]],
        )
        td.set(MISHEAR, torch.tensor([0.25, 0.25]).expand(rows.shape[0], 2))
        if not common:
            return base._step(td)
        draws = _CommonDraws(base, torch.zeros(0))
        gen = torch.Generator().manual_seed(5)
        draws.table = torch.rand(rows.shape[0], 4, draws.width, generator=gen)
        draws.ep = torch.arange(rows.shape[0])
        draws.turn = rows[:, Col.TURN].long()
        with draws.patched():
            out = base._step(td)
        assert not any(k in vars(base) for k in ("_rand", "_look", "_mishear"))
        assert base.user is None or "respond" not in vars(base.user)
        return out

    base.set_seed(3)
    own, common = _outcome_freq(x, step(False)), _outcome_freq(x, step(True))
    for k in own.keys() | common.keys():
        p, q = own.get(k, 0.0), common.get(k, 0.0)
        assert abs(p - q) <= 5 * math.sqrt(2 * max(p, q) * (1 - min(p, q)) / n) + 3e-3, (k, p, q)


def test_hindsight_bound_is_above_the_exact_optimum(tiny):
    """argmax mode, where the DP is exact: E[Z] >= V* (within the MC interval), and the
    relaxation is not far above it on the tiny task."""
    from findrl.evaluation.optimum import hindsight_bound

    env = _env(tiny, batch=256, mode="argmax", max_turns=4)
    exact = optimal_value(env, 256, seed=3, horizons=(4,))
    assert exact.exact
    b = hindsight_bound(env, 256, seed=3)
    assert not b.open_.any() and b.depth <= 4
    assert b.ci95()[1] >= exact.mean()[0]
    # path by path: Z >= the exact value of the episode's own start state
    assert bool((b.z >= exact.lo - 1e-5).float().mean() > 0.5)
    assert b.mean() - exact.mean()[0] < 1.0


def test_hindsight_value_is_the_best_action_sequence_under_known_draws(tiny):
    """Each episode's Z is the best return over every allowed action sequence, stepped
    without merging states, with the same draws (brute force, 3 turns, sample mode)."""
    from findrl.envs.find_env import MISHEAR
    from findrl.evaluation.optimum import _CommonDraws, hindsight_bound

    env = _env(tiny, batch=8, mode="sample", max_turns=3)
    b = hindsight_bound(env, 6, seed=4)
    base = _model(env).base
    draws = _CommonDraws(base, torch.zeros(0))
    draws.table = torch.rand(6, 3, draws.width, generator=torch.Generator().manual_seed(4))
    states, ep = start_states(env, 6, seed=4), torch.arange(6)
    ret, best = torch.zeros(6), torch.full((6,), -torch.inf)
    for _ in range(3):
        xs, pairs = base.observe(states)["action_mask"].nonzero(as_tuple=True)
        td = TensorDict(
            {"state": states[xs].contiguous(), "action": pairs}, batch_size=[xs.numel()]
        )
        td.set(MISHEAR, torch.tensor([0.25, 0.25]).expand(xs.numel(), 2))
        draws.ep, draws.turn = ep[xs], states[xs][:, Col.TURN].long()
        with draws.patched():
            out = base._step(td)
        ret = ret[xs] + out["reward"].squeeze(1)
        done = out["done"].squeeze(1)
        best = best.scatter_reduce(0, draws.ep[done], ret[done], "amax")
        states, ep, ret = out["state"][~done], draws.ep[~done], ret[~done]
    assert not states.shape[0]
    assert torch.equal(best, b.z), (best, b.z)


def test_hindsight_bound_is_above_every_policy_in_sample_mode(tiny):
    from findrl.evaluation.optimum import hindsight_bound
    from findrl.policies.hbatn import HbatnPolicy
    from findrl.policies.scripted import CorpusExpertPolicy, RandomPolicy

    task, _, _, table = tiny
    env = _env(tiny, batch=256, mode="sample", max_turns=6)
    b = hindsight_bound(env, 512, seed=3)
    assert b.depth >= 1 and b.nodes[0] == 512
    pairs = list(task.hel_pairs)
    policies = {
        "hbatn": HbatnPolicy(task, pairs),
        "expert": CorpusExpertPolicy(table, task, pairs),
        "random": RandomPolicy(len(pairs), seed=0),
    }
    for name, policy in policies.items():
        res = evaluate_policy(env, policy, 512, 6, seed=3)
        assert res.intervals["return"][0] <= b.ci95()[1], (name, res.avg_return, b.mean())
    # and above the DP's lower bound (short horizon, pruned answers at their worst)
    lo, _ = solve(
        env, start_states(env, 16, seed=3), OptimumConfig(eps=0.01, horizon=2)
    ).mean_value()
    assert b.ci95()[1] >= lo
    # a cut search is still a bound: open episodes get the best return still possible
    cut = hindsight_bound(env, 512, seed=3, depth=1)
    assert bool((cut.z >= b.z - 1e-6).all()) and cut.mean() > b.mean()


def test_hindsight_bound_refuses_what_it_does_not_cover(tiny):
    from findrl.envs.rewards import RewardConfig
    from findrl.evaluation.optimum import hindsight_bound

    task, sim, opening, _ = tiny
    env = make_env(task, sim, opening, batch=4, reward=RewardConfig(step=0.5))
    with pytest.raises(ValueError, match=r"needs step <= 0 and success >= failure"):
        hindsight_bound(env, 4, seed=0)
    with pytest.raises(ValueError, match=r"depth = 0: expected >= 1 or None"):
        hindsight_bound(_env(tiny), 4, seed=0, depth=0)
