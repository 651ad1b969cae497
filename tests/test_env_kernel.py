"""``env.compiled`` (the C++ kernel of findrl/envs/kernel.cpp) gives the rollouts of the tensor
code bit for bit.

Same seed, same actions (from a generator of their own), 200 steps of ``step_and_maybe_reset``
with the auto-reset of finished episodes: every tensor of every step's output and of the next
input is identical with the flag on and off, in each configuration the kernel covers (errors
on and off, the perception profile, the preconditions' penalty and mask, argmax, the
realistic observation, the uncached path), and the env's generator is left in the same state.
The kernel is built on first use (a minute or two); without a C++ compiler these tests skip
and ``env.compiled=true`` raises an error naming the flag.
"""

from __future__ import annotations

import logging

import pytest
import torch

from findrl.envs import FindEnvConfig, kernel
from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
from tests.test_env_devices import _assert_same, _trace

needs_compiler = pytest.mark.skipif(
    kernel.build_tools_missing() is not None, reason=str(kernel.build_tools_missing())
)


def _env(task, sim, opening, batch, compiled, *, seed=0, error=None, mode="penalty", **cfg):
    env_cfg = FindEnvConfig(batch_size=batch, max_turns=6, compiled=compiled, **cfg)
    error = error or ErrorConfig(p_ot=0.25, p_l=0.25)
    return build_env(task, sim, opening, env_cfg, error, PreconditionConfig(mode=mode), seed=seed)


CONFIGS = {
    "errors": {},
    "no errors": {"error": ErrorConfig(p_ot=0.0, p_l=0.0)},
    "one slot": {"error": ErrorConfig(p_ot=0.0, p_l=0.6)},
    "perception": {"error": ErrorConfig(kind="perception", profile="text")},
    "perception wav": {"error": ErrorConfig(kind="perception", profile="wav")},
    "mask": {"mode": "mask"},
    "no preconditions": {"mode": "none"},
    "argmax": {"simulator_mode": "argmax"},
    "realistic": {"observation": "realistic", "error": ErrorConfig(kind="perception")},
    "uncached": {"draw_cache": False},
    "all devices off": {"draw_cache": False, "embedding_shortcut": False, "copy_merge": False},
}


@needs_compiler
@pytest.mark.parametrize("batch", [8, 300])
@pytest.mark.parametrize("config", list(CONFIGS))
def test_compiled_gives_the_rollouts_of_the_tensor_code(
    study_task, study_simulator, study_opening, config, batch
):
    kw = CONFIGS[config]
    envs = [_env(study_task, study_simulator, study_opening, batch, c, **kw) for c in (False, True)]
    assert envs[1].base_env._kernel is not None and envs[0].base_env._kernel is None
    slow, fast = (_trace(e, 200, 1) for e in envs)
    assert sum(bool(s["next.done"].any()) for s in fast) > 20  # partial resets happened
    _assert_same(slow, fast)
    # the same numbers drawn: the generators are in the same state
    assert torch.equal(envs[0].base_env._rng.get_state(), envs[1].base_env._rng.get_state())


@needs_compiler
def test_compiled_at_a_large_batch_and_another_seed(study_task, study_simulator, study_opening):
    envs = [
        _env(study_task, study_simulator, study_opening, 4096, c, seed=7) for c in (False, True)
    ]
    _assert_same(*(_trace(e, 40, 3) for e in envs))


@needs_compiler
def test_compiled_switched_on_and_off_between_steps(study_task, study_simulator, study_opening):
    """The flag read at each step: a rollout that switches it midway is the tensor code's."""
    ref = _trace(_env(study_task, study_simulator, study_opening, 64, False), 60, 2)
    env = _env(study_task, study_simulator, study_opening, 64, False)
    g = torch.Generator().manual_seed(2)
    td, out = env.reset(), []
    for t in range(60):
        env.base_env.cfg.compiled = t % 20 >= 10
        td.set("action", torch.randint(env.base_env.n_pairs, env.batch_size, generator=g))
        stepped, td = env.step_and_maybe_reset(td)
        leaves = stepped.flatten_keys(".").to_dict()
        leaves.update({f"root.{k}": v for k, v in td.flatten_keys(".").to_dict().items()})
        out.append(leaves)
    assert env.base_env._kernel is not None
    _assert_same(ref, out)


@needs_compiler
def test_a_persona_user_runs_the_tensor_code(study_task, study_simulator, study_opening, caplog):
    from findrl.participants import persona

    def env(compiled):
        cfg = FindEnvConfig(batch_size=32, max_turns=6, compiled=compiled)
        return build_env(study_task, study_simulator, study_opening, cfg, ErrorConfig(),
                         PreconditionConfig(), seed=0, participant=persona("terse"))  # fmt: skip

    with caplog.at_level(logging.WARNING, logger="findrl.envs.kernel"):
        fast = env(True)
    assert fast.base_env._kernel is None and "persona user" in caplog.text
    _assert_same(_trace(env(False), 40, 1), _trace(fast, 40, 1))


def test_no_compiler_is_an_error_naming_the_flag(
    study_task, study_simulator, study_opening, monkeypatch
):
    from findrl.envs import kernel

    kernel.load_kernel.cache_clear()
    monkeypatch.setenv("CXX", "/nonexistent/c++")
    try:
        with pytest.raises(kernel.KernelUnavailable, match=r"env.compiled = true .*compiler"):
            _env(study_task, study_simulator, study_opening, 8, True)
    finally:
        kernel.load_kernel.cache_clear()


def test_compiled_must_be_a_bool():
    with pytest.raises(ValueError, match=r"env.compiled = 'yes': allowed: true, false"):
        FindEnvConfig(compiled="yes")
    assert FindEnvConfig().compiled is False


@needs_compiler
def test_the_kernel_row_merges_are_the_copies_of_merge_py(
    study_task, study_simulator, study_opening
):
    """merge_rows = copy_rows_ into a clone, spread_rows = copy_rows_ into new_empty (on the
    reset rows), for each dtype and shape a step's entries have."""
    from findrl.envs import FindEnv
    from findrl.envs.merge import copy_rows_

    cfg = FindEnvConfig(batch_size=4, compiled=True)
    kernel = FindEnv(cfg, study_simulator, study_task, study_opening)._kernel
    g = torch.Generator().manual_seed(0)
    rows = torch.tensor([0, 3, 4, 9])
    entries = [((10, 27), torch.float32), ((10, 50), torch.int16), ((10, 1), torch.bool)]
    entries += [((10, 3), torch.int64), ((10,), torch.float32)]
    for shape, dtype in entries:
        old = (torch.rand(shape, generator=g) * 5).to(dtype)
        part = (torch.rand((4, *shape[1:]), generator=g) * 5).to(dtype)
        want = copy_rows_(old.clone(), rows, part)
        got = kernel.merge_rows(old, rows, part)
        assert got.dtype == dtype and torch.equal(got, want) and got.data_ptr() != old.data_ptr()
        spread = kernel.spread_rows(10, rows, part)
        assert spread.shape == old.shape and torch.equal(spread[rows], part)
    with pytest.raises(RuntimeError, match="out of range"):
        kernel.merge_rows(old, torch.tensor([0, 3, 4, 10]), part)


@needs_compiler
def test_the_kernel_tables_are_the_samplers_bits(study_task, study_simulator, study_opening):
    """The misses' path of the kernel (codes, logits by functions, shift, running sums) gives
    SimulatorSampler's tables bit for bit, at sizes below and above the embedding shortcut."""
    from findrl.envs import FindEnv

    env = FindEnv(FindEnvConfig(batch_size=8, compiled=True), study_simulator, study_task,
                  study_opening)  # fmt: skip
    sizes = torch.tensor([s for _, s in env.features.blocks])
    g = torch.Generator().manual_seed(0)
    for m in (64, 300, 600):
        codes = (torch.rand(m, len(sizes), generator=g) * sizes).long()
        with torch.no_grad():
            assert torch.equal(env._kernel_logits(codes), env._logits(codes))
            logits = env._logits(codes) * 3  # wider spreads too
            weights = env._kernel.shifted_logits(logits).exp_()
            fast = env._kernel.cum_tables(weights, env._table_rows)
            assert torch.equal(fast, env._tables(logits))


@needs_compiler
def test_a_compiled_env_copies_and_pickles(study_task, study_simulator, study_opening):
    """The copy rebuilds its kernel on first use and goes on as the original does."""
    import copy
    import pickle

    env = _env(study_task, study_simulator, study_opening, 32, True)
    ref = _trace(env, 30, 1)
    for clone in (copy.deepcopy, lambda e: pickle.loads(pickle.dumps(e))):
        other = clone(env)
        other.base_env.set_seed(0)
        env.base_env.set_seed(0)
        assert other.base_env._kernel is None
        _assert_same(_trace(env, 30, 1), _trace(other, 30, 1))
        assert other.base_env._kernel is not None
    assert len(ref) == 30


def test_env_compiled_is_a_config_key():
    from findrl.config import compose, group

    assert group(compose(["env.compiled=true"]), "env").compiled is True
    assert group(compose(), "env").compiled is False


@needs_compiler
def test_mishearing_that_differs_by_row_runs_the_tensor_code(
    study_task, study_simulator, study_opening
):
    from tensordict import TensorDict

    from findrl.envs.state import MISHEAR

    base = _env(study_task, study_simulator, study_opening, 4, True).base_env
    same = TensorDict({MISHEAR: torch.tensor([0.25, 0.1]).expand(4, 2)}, batch_size=[4])
    equal = TensorDict({MISHEAR: torch.tensor([[0.25, 0.1]] * 4)}, batch_size=[4])
    differ = TensorDict({MISHEAR: torch.tensor([[0.25, 0.1]] * 3 + [[0.5, 0.1]])}, batch_size=[4])
    assert base._kernel_now(same) is not None and base._kernel_now(equal) is not None
    assert base._kernel_now(differ) is None  # the kernel reads one (p_ot, p_l) pair
    assert base._kernel_now() is not None
