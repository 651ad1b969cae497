"""Each speed device of FindEnv (the flags of FindEnvConfig) gives the same rollouts on and off.

Same seed, same actions (from a generator of their own), 200 steps of ``step_and_maybe_reset``
with the auto-reset of finished episodes: every tensor of every step's output and of the
reset input (observation, reward, done, the packed state, ...) is identical with the device
on and off: the draw-table cache against the uncached path, the embedding shortcut against the
simulator's own one-hot ``logits``, the copy merge of partial resets against TorchRL's own
``_update_during_reset``.
"""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from findrl.envs import FindEnv, FindEnvConfig
from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
from findrl.envs.merge import merge_partial_reset
from findrl.envs.transforms import FindTransformedEnv

DEVICES = ("draw_cache", "embedding_shortcut", "copy_merge")


def _env(task, sim, opening, batch: int, seed: int = 0, mode: str = "sample", **flags):
    cfg = FindEnvConfig(batch_size=batch, max_turns=6, simulator_mode=mode, **flags)
    return build_env(task, sim, opening, cfg, ErrorConfig(p_ot=0.25, p_l=0.25),
                     PreconditionConfig(), seed=seed)  # fmt: skip


def _trace(env, steps: int, seed: int) -> list[dict[str, torch.Tensor]]:
    """Every leaf of each step's output and of the next input, for ``steps`` steps of
    random actions drawn from their own generator."""
    g = torch.Generator().manual_seed(seed)
    n = env.base_env.n_pairs
    td = env.reset()
    out = []
    for _ in range(steps):
        td.set("action", torch.randint(n, env.batch_size, generator=g))
        stepped, td = env.step_and_maybe_reset(td)
        leaves = stepped.flatten_keys(".").to_dict()
        leaves.update({f"root.{k}": v for k, v in td.flatten_keys(".").to_dict().items()})
        out.append(leaves)
    return out


def _assert_same(a, b) -> None:
    assert len(a) == len(b)
    for t, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x.keys() == y.keys(), t
        for k in x:
            assert x[k].dtype == y[k].dtype and torch.equal(x[k], y[k]), (t, k)


@pytest.mark.parametrize("batch", [8, 300])
@pytest.mark.parametrize("device", DEVICES)
def test_a_device_on_and_off_gives_identical_rollouts(
    study_task, study_simulator, study_opening, device, batch
):
    on = _trace(_env(study_task, study_simulator, study_opening, batch, **{device: True}), 200, 1)
    off = _trace(_env(study_task, study_simulator, study_opening, batch, **{device: False}), 200, 1)
    assert sum(bool(s["next.done"].any()) for s in on) > 20  # partial resets happened
    _assert_same(on, off)


def test_all_devices_off_is_the_default_stream_at_a_large_batch(
    study_task, study_simulator, study_opening
):
    fast = _trace(_env(study_task, study_simulator, study_opening, 2048, seed=3), 60, 2)
    slow = _trace(
        _env(study_task, study_simulator, study_opening, 2048, seed=3,
             **dict.fromkeys(DEVICES, False)),
        60, 2,
    )  # fmt: skip
    _assert_same(fast, slow)


def test_argmax_mode_devices_on_and_off(study_task, study_simulator, study_opening):
    on = _trace(_env(study_task, study_simulator, study_opening, 64, mode="argmax"), 100, 4)
    flags = dict.fromkeys(DEVICES, False)
    off = _trace(_env(study_task, study_simulator, study_opening, 64, mode="argmax", **flags),
                 100, 4)  # fmt: skip
    _assert_same(on, off)


def test_the_embedding_shortcut_gives_the_bits_of_the_one_hot_matmul(
    study_task, study_simulator, study_opening
):
    """On as many moves as the uncached path or the optimum's expanded batches meet (the
    cached path's misses are below SHORTCUT_FROM and never take the shortcut)."""
    from findrl.envs.sampler import SHORTCUT_FROM

    env = FindEnv(FindEnvConfig(batch_size=8), study_simulator, study_task, study_opening)
    sizes = torch.tensor([s for _, s in env.features.blocks])
    g = torch.Generator().manual_seed(0)
    for m in (SHORTCUT_FROM, 3000):
        codes = (torch.rand(m, len(sizes), generator=g) * sizes).long()
        with torch.no_grad():
            env.cfg.embedding_shortcut = True
            fast = env._logits(codes)
            env.cfg.embedding_shortcut = False
            slow = env._logits(codes)
        assert torch.equal(fast, slow)
    uncached = {"draw_cache": False}
    on = _trace(_env(study_task, study_simulator, study_opening, 2048, **uncached), 20, 5)
    flags = {**uncached, "embedding_shortcut": False}
    off = _trace(_env(study_task, study_simulator, study_opening, 2048, **flags), 20, 5)
    _assert_same(on, off)


def test_the_copy_merge_matches_torchrl_merge_on_a_reset_input(
    study_task, study_simulator, study_opening
):
    """merge_partial_reset itself against TorchRL's _update_during_reset, entry by entry,
    including an entry only the input has and one only the reset has."""
    from torchrl.envs.utils import _update_during_reset

    env = _env(study_task, study_simulator, study_opening, 16)
    td = env.rand_step(env.reset())["next"]
    td.set("only_input", torch.ones(16, 2))
    reset = torch.zeros(16, 1, dtype=torch.bool)
    reset[[0, 5, 6]] = True
    td.set("_reset", reset)
    part = env.base_env._reset(td.clone())
    part.set("only_reset", torch.full((16, 3), 7))
    ours = merge_partial_reset(td.clone(), part.clone(), ["_reset"])
    theirs = _update_during_reset(part.clone(), td.clone(), ["_reset"])
    assert ours is not None and set(ours.keys()) == set(theirs.keys())
    for k in theirs.keys():  # noqa: SIM118 - a TensorDict's keys
        assert torch.equal(ours[k], theirs[k]), k
    # all rows or none: TorchRL's merge runs
    td.set("_reset", torch.ones(16, 1, dtype=torch.bool))
    assert merge_partial_reset(td, part, ["_reset"]) is None


def test_specs_declare_the_state_that_step_reads(study_task, study_simulator, study_opening):
    env = FindEnv(FindEnvConfig(batch_size=5), study_simulator, study_task, study_opening)
    assert "state" in env.state_spec.keys()  # noqa: SIM118 - a Composite's keys
    assert "state" in env.full_state_spec.keys()  # noqa: SIM118
    assert env.state_spec["state"] == env.observation_spec["state"]
    check_env_specs(env, seed=0)
    off = FindEnvConfig(batch_size=5, **dict.fromkeys(DEVICES, False))
    check_env_specs(FindEnv(off, study_simulator, study_task, study_opening), seed=0)
    assert isinstance(_env(study_task, study_simulator, study_opening, 5), FindTransformedEnv)


def test_a_flag_that_is_not_a_bool_names_the_key():
    with pytest.raises(ValueError, match=r"env.draw_cache = 'yes': allowed: true, false"):
        FindEnvConfig(draw_cache="yes")
    assert dataclasses.asdict(FindEnvConfig()).keys() >= set(DEVICES)


def test_the_draw_cache_finds_every_kept_move_across_merges():
    """DrawCache against a dict: new moves in batches (sorted, unique, not kept yet), past
    RECENT_MOVES (the recent keys merge into the others) and past slot rebuilds; find gives
    each kept key its column and -1 to the others, whichever array holds it."""
    from findrl.envs.draw_cache import RECENT_MOVES, DrawCache

    g = torch.Generator().manual_seed(0)
    cache, ref = DrawCache(torch.int32), {}
    assert torch.equal(cache.find(torch.tensor([3, 5], dtype=torch.int32)), torch.tensor([-1, -1]))
    sizes = [1, 7, 300, RECENT_MOVES, 900, 5, 1100, 760]
    pool = torch.randperm(1 << 20, generator=g)[: sum(sizes)].to(torch.int32)
    merged = False
    for batch in pool.split(sizes):
        new = batch.sort().values
        tables = torch.rand(4, new.numel(), generator=g)
        cols = cache.add(new, tables)
        ref.update(zip(new.tolist(), cols.tolist(), strict=True))
        merged |= cache.recent.numel() == 0
        probe = torch.cat([pool, pool + (1 << 20)])[torch.randperm(2 * pool.numel(), generator=g)]
        want = torch.tensor([ref.get(k, -1) for k in probe.tolist()])
        assert torch.equal(cache.find(probe), want)
        assert len(cache) == len(ref) and cache.keys.numel() + cache.recent.numel() == len(ref)
        assert torch.equal(cache.table[:, cols], tables)
    assert merged and cache.keys.numel() > RECENT_MOVES
