"""Bad input to an entry point: one line naming the key or file, exit code 2, no new files."""

from __future__ import annotations

import logging
import sys

import pytest

from findrl.cli.entry import ExitCode

BAD_OVERRIDES = [
    (["error.p_ot=2"], "error.p_ot = 2.0: expected a probability in [0, 1]"),
    (["seed=foo"], "seed = 'foo': expected an integer >= 0"),
    (["seed=-3"], "seed = -3: expected an integer >= 0"),
    (["buffer.batch_size=100000"], "buffer.batch_size = 100000: expected <= buffer.size (50000)"),
    (["buffer.size=0"], "buffer.size = 0: expected >= 1"),
    (["agent.dqn.gamma=1.5"], "agent.dqn.gamma = 1.5: expected [0, 1]"),
    (["agent.dqn.lr=-1"], "agent.dqn.lr = -1.0: expected > 0"),
    (["agent.dqn.dropout_draws=packed"], "agent.dqn.dropout_draws = packed: needs agent.dqn"),
    (["agent.dagger.lr=0"], "agent.dagger.lr = 0.0: expected > 0"),
    (["agent.dagger.warmup_iteration=30"], "agent.dagger.warmup_iteration = 30: expected 1..25"),
    (["simulator.trainer.lr=-1"], "simulator.trainer.lr = -1.0: expected > 0"),
    (["env.max_turns=0"], "env.max_turns = 0: expected at least 1"),
    (["trainer.eval_episodes=0"], "trainer.eval_episodes = 0: expected >= 1"),
    (["preconditions.z=-1"], "preconditions.z = -1.0: expected >= 0"),
    (["corpus=file"], "corpus.path = None: 'source: file' needs the path"),
    (["corpus=file", "corpus.path=/no/such.jsonl"], "/no/such.jsonl: No such file or directory"),
    (["task.locations.0.kind=spaceship"], "find_study.yaml: field 'locations[0].kind'"),
    (["task.locations.1.synonyms=[cupboard]"], "'cupboard': already names"),
    (["participant=impatient", "participant.patience=0"], "participant.patience = 0: expected"),
]


@pytest.mark.parametrize(("overrides", "message"), BAD_OVERRIDES)
def test_bad_config_is_one_line_exit_2_and_no_files(
    tmp_path, monkeypatch, capsys, overrides, message
):
    from findrl.cli import train_simulator

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.delenv("FINDRL_DEBUG", raising=False)
    monkeypatch.setattr(sys, "argv", ["findrl.train_simulator", *overrides])
    with pytest.raises(SystemExit) as e:
        train_simulator.main()
    err = capsys.readouterr().err
    assert e.value.code == ExitCode.bad_input
    assert err.startswith("findrl.train_simulator: error: ") and message in err, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # the run folder Hydra made is gone
    # and no log handler still writes there (a closed one would reopen the file and raise)
    assert not [
        h
        for h in logging.getLogger().handlers
        if isinstance(h, logging.FileHandler) and h.baseFilename.startswith(str(tmp_path))
    ]
    logging.getLogger("findrl.test").warning("logged after the run folder went")


def test_bad_corpus_line_names_the_file_and_line(tmp_path, monkeypatch, capsys):
    from findrl.cli import train_simulator

    corpus = tmp_path / "c.jsonl"
    corpus.write_text('{"id": "x"}\n')
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(sys, "argv", ["t", "corpus=file", f"corpus.path={corpus}"])
    with pytest.raises(SystemExit) as e:
        train_simulator.main()
    assert e.value.code == ExitCode.bad_input
    assert (
        f"{corpus}:1: field 'eld_knows_location' = None: required field" in capsys.readouterr().err
    )
    assert list(work.iterdir()) == []


def test_debug_switch_gives_the_traceback(tmp_path, monkeypatch, capsys):
    from findrl.cli import train_simulator

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("FINDRL_DEBUG", "1")
    monkeypatch.setattr(sys, "argv", ["t", "error.p_ot=2"])
    with pytest.raises(SystemExit) as e:  # Hydra prints the traceback and exits with 1
        train_simulator.main()
    err = capsys.readouterr().err
    assert e.value.code == ExitCode.error
    assert "Traceback" in err and "ValueError: error.p_ot = 2.0" in err
