"""Kill-and-resume: a run interrupted at any point and resumed ends with the same weights.

A kill is an exception no code catches (``_Kill``, a ``BaseException``) raised at a chosen
point; the run folder then holds what a SIGKILL there would leave (every file is written
atomically). ``trainer.resume=true`` continues in the same folder.
"""

from __future__ import annotations

import pytest
import torch

from findrl.cli import train
from findrl.config import compose
from findrl.experiment.experiment import Experiment
from findrl.trainers.dagger import DaggerTrainer
from findrl.trainers.dqn import DqnTrainer

from .test_pipeline import SMALL


class _Kill(BaseException):
    """Stands for SIGKILL: nothing in findrl catches it."""


def _kill_on_call(monkeypatch, owner, name, n, *, after=True):
    """Raise _Kill at the ``n``-th call of ``owner.name``: after it returns, or instead of it."""
    original, calls = getattr(owner, name), []

    def wrapped(*args, **kwargs):
        calls.append(1)
        if len(calls) == n and not after:
            raise _Kill
        out = original(*args, **kwargs)
        if len(calls) == n:
            raise _Kill
        return out

    monkeypatch.setattr(owner, name, wrapped)


KILLS = {
    "after the simulator": lambda mp: _kill_on_call(mp, Experiment, "warm_up", 1, after=False),
    "mid-DAgger, after iteration 1": lambda mp: _kill_on_call(mp, DaggerTrainer, "save_state", 1),
    "mid-DAgger, inside iteration 2": lambda mp: _kill_on_call(
        mp, DaggerTrainer, "fit_aggregate", 2, after=False
    ),
    "before the first DQN state": lambda mp: _kill_on_call(
        mp, DqnTrainer, "save_state", 1, after=False
    ),
    "mid-DQN": lambda mp: _kill_on_call(mp, DqnTrainer, "save_state", 1),
    "before the final evaluation": lambda mp: _kill_on_call(
        mp, Experiment, "cross_evaluate", 1, after=False
    ),
}


def _weights(folder):
    names = [n for n in ("warmup.pt", "best.pt", "final.pt") if (folder / n).exists()]
    return {n: torch.load(folder / n, weights_only=True)["state_dict"] for n in names}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    train.run(compose(["+experiment=dqn_warm", *SMALL]), out)
    return _weights(out)


def _kill_and_resume(point, tmp_path, monkeypatch, experiment="dqn_warm"):
    with monkeypatch.context() as mp:
        KILLS[point](mp)
        with pytest.raises(_Kill):
            train.run(compose([f"+experiment={experiment}", *SMALL]), tmp_path)
    train.run(compose([f"+experiment={experiment}", *SMALL, "trainer.resume=true"]), tmp_path)
    return _weights(tmp_path)


def _assert_identical(a, b):
    for ck in a:
        assert a[ck].keys() == b[ck].keys()
        for k in a[ck]:
            assert torch.equal(a[ck][k], b[ck][k]), (ck, k)


def test_kill_inside_a_dagger_iteration_resumes_exactly(tmp_path, monkeypatch, uninterrupted):
    _assert_identical(
        uninterrupted, _kill_and_resume("mid-DAgger, inside iteration 2", tmp_path, monkeypatch)
    )


@pytest.mark.slow
@pytest.mark.parametrize("point", [p for p in KILLS if p != "mid-DAgger, inside iteration 2"])
def test_kill_anywhere_resumes_exactly(point, tmp_path, monkeypatch, uninterrupted):
    _assert_identical(uninterrupted, _kill_and_resume(point, tmp_path, monkeypatch))


@pytest.mark.slow
def test_cold_start_killed_before_the_first_dqn_state_resumes_exactly(tmp_path, monkeypatch):
    # no warm-up whose resume state restores torch's stream: DQN seeds it itself
    full = tmp_path / "full"
    full.mkdir()
    train.run(compose(["+experiment=dqn_cold", *SMALL]), full)
    part = tmp_path / "part"
    part.mkdir()
    resumed = _kill_and_resume("before the first DQN state", part, monkeypatch, "dqn_cold")
    assert set(resumed) == {"best.pt", "final.pt"}
    _assert_identical(_weights(full), resumed)
