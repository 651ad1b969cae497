from __future__ import annotations

from pathlib import Path

import pytest
import torch

from findrl.task import FindTask, load_task

# pytest-xdist runs two workers on two cores: one torch thread each avoids oversubscription
torch.set_num_threads(1)

#: A fixed find_study room (object -> location) for tests of trials with a person.
STUDY_PLACEMENT = {
    "red_cup": "drawer",
    "green_cup": "shelf",
    "yellow_cup": "cabinet",
    "red_ball": "shelf",
    "green_ball": "cabinet",
    "yellow_ball": "drawer",
    "white_ball": "shelf",
}

#: The authors' published expert table; tests that read it skip when it is absent.
RULE_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "find_rule_data.json"


def make_env(
    task,
    sim,
    opening,
    *,
    batch=8,
    p=0.25,
    mode="penalty",
    obs="paper",
    reward=None,
    seed=0,
    max_turns=20,
):
    """FindEnv with its transforms, as the tests build it (error p on both slots)."""
    from findrl.envs import FindEnvConfig
    from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env

    return build_env(
        task,
        sim,
        opening,
        FindEnvConfig(batch_size=batch, max_turns=max_turns, observation=obs),
        ErrorConfig(p_ot=p, p_l=p),
        PreconditionConfig(mode=mode),
        reward,
        seed=seed,
    )


@pytest.fixture(scope="session")
def study_task() -> FindTask:
    return load_task("find_study")


@pytest.fixture(scope="session")
def kitchen_task() -> FindTask:
    return load_task("kitchen")


@pytest.fixture(scope="session")
def study_corpus(study_task):
    from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus

    return generate_corpus(study_task, SyntheticCorpusConfig(n_trials=100, seed=0))


@pytest.fixture(scope="session")
def study_simulator(study_task, study_corpus):
    """A user simulator trained here on the default synthetic corpus (about a second)."""
    from findrl.trainers import SimulatorTrainer

    trainer = SimulatorTrainer(study_task, study_corpus)
    trainer.fit()
    return trainer.model


#: A find_study simulator trained once (SimulatorTrainer's defaults on ``study_corpus``) and
#: shipped, for the tests that pin a seeded stream by digest: a simulator trained in the test
#: session differs in its last bits from one CPU to another (AVX2 vs AVX-512 kernels), and so
#: would every digest taken on it. Re-made with ``tests/data/README.md``'s command.
SAVED_STUDY_SIMULATOR = Path(__file__).parent / "data" / "find_study_simulator.pt"


@pytest.fixture(scope="session")
def saved_study_simulator(study_task):
    """The shipped find_study simulator (see :data:`SAVED_STUDY_SIMULATOR`)."""
    from findrl.modules.user_simulator import UserSimulator

    return UserSimulator.load_checkpoint(SAVED_STUDY_SIMULATOR, study_task)


@pytest.fixture(scope="session")
def study_opening(study_task, study_corpus):
    from findrl.envs import EldOpening

    return EldOpening.from_trials(study_corpus, study_task)


@pytest.fixture(autouse=True, scope="session")
def _cache_in_tmp(tmp_path_factory):
    """Trained default simulators are cached in a session folder, not in ~/.cache."""
    import os

    old = os.environ.get("FINDRL_CACHE")
    os.environ["FINDRL_CACHE"] = str(tmp_path_factory.mktemp("findrl-cache"))
    yield
    if old is None:
        os.environ.pop("FINDRL_CACHE", None)
    else:
        os.environ["FINDRL_CACHE"] = old


@pytest.fixture(scope="session")
def study_da_folder(study_task, study_corpus, tmp_path_factory):
    """A small DA classifier trained here on the default corpus and saved (seconds, one core)."""
    from findrl.perception.da_classifier import DaClassifierConfig
    from findrl.perception.da_trainer import train_da_classifier

    # ALBERT alone on the corpus (seconds): the ensemble and phrases have their own tests
    cfg = DaClassifierConfig(
        epochs=6, n_aug=0, synonyms="none", lr=3e-3, patience=None, phrases=None, ngram_weight=0
    )
    classifier, _ = train_da_classifier(study_task, study_corpus, cfg)
    return classifier.save(tmp_path_factory.mktemp("da") / "classifier")


@pytest.fixture(scope="module")
def transitions(study_task, study_simulator, study_opening):
    """3,072 stored transitions of a random policy, with and without an action mask (the DQN
    update tests' replay buffers): masked -> (env, pairs, steps)."""
    from findrl.policies import RandomPolicy

    out = {}
    for masked in (False, True):
        env = make_env(
            study_task,
            study_simulator,
            study_opening,
            batch=64,
            mode="mask" if masked else "penalty",
            seed=3,
        )
        pairs = env.base_env.pairs
        policy, td, steps = RandomPolicy(len(pairs), masked=masked, seed=1), env.reset(), []
        for _ in range(48):
            o, td = env.step_and_maybe_reset(policy(td))
            steps.append(o.clone())
        out[masked] = (env, pairs, steps)
    return out
