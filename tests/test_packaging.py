"""The installable package: configs found through importlib.resources, console scripts, and
progress bars that stay off where nobody watches."""

from __future__ import annotations

import importlib
import logging
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.paths import REPO_CONF, find_conf_dir
from findrl.utils.progress import progress_disabled

ROOT = Path(__file__).resolve().parents[1]

SCRIPTS = {
    "findrl-train": "findrl.cli.train:main",
    "findrl-evaluate": "findrl.cli.evaluate:main",
    "findrl-interact": "findrl.cli.interact:main",
    "findrl-user-study": "findrl.cli.user_study:main",
    "findrl-train-simulator": "findrl.cli.train_simulator:main",
    "findrl-train-da-classifier": "findrl.cli.train_da_classifier:main",
    "findrl-corpus": "findrl.cli.corpus:main",
    "findrl-report": "findrl.cli.report:main",
    "findrl-evaluate-perception": "findrl.cli.evaluate_perception:main",
    "findrl-calibrate-errors": "findrl.cli.calibrate_errors:main",
}
#: the Hydra apps: `--cfg job` composes the config from CONF_DIR and prints it
HYDRA_APPS = ["findrl-train", "findrl-evaluate", "findrl-interact", "findrl-user-study",
              "findrl-train-simulator", "findrl-train-da-classifier"]  # fmt: skip


# -- configs ------------------------------------------------------------------------------------
def test_findrl_conf_overrides_and_empty_counts_as_unset(tmp_path):
    assert find_conf_dir({"FINDRL_CONF": str(tmp_path)}) == tmp_path
    assert find_conf_dir({"FINDRL_CONF": ""}) == REPO_CONF == ROOT / "conf"
    assert find_conf_dir({}) == REPO_CONF


def test_installed_layout_finds_the_package_configs(tmp_path, monkeypatch):
    # a package laid out as the wheel installs findrl: pkg/__init__.py, pkg/conf/config.yaml
    pkg = tmp_path / "site" / "fake_findrl_pkg"
    (pkg / "conf" / "task").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "conf" / "config.yaml").write_text("seed: 0\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    no_checkout = tmp_path / "no_checkout" / "conf"
    found = find_conf_dir({}, repo_conf=no_checkout, package="fake_findrl_pkg")
    assert found == pkg / "conf"
    (pkg / "conf" / "config.yaml").unlink()
    with pytest.raises(FileNotFoundError, match=r"no config.yaml in .*no_checkout.*FINDRL_CONF"):
        find_conf_dir({}, repo_conf=no_checkout, package="fake_findrl_pkg")


@pytest.mark.slow
def test_wheel_carries_every_config(tmp_path):
    import subprocess

    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "--no-index", "-w", str(tmp_path), str(ROOT)],
        check=True,
    )  # fmt: skip
    (wheel,) = tmp_path.glob("findrl-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    want = {f"findrl/conf/{p.relative_to(ROOT / 'conf')}" for p in (ROOT / "conf").rglob("*.yaml")}
    assert want and want <= names
    assert "findrl/data/perception_profile_find_study_text.json" in names


# -- console scripts ----------------------------------------------------------------------------
def test_console_scripts_are_declared():
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert declared == SCRIPTS


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_console_script_targets_import(script):
    module, func = SCRIPTS[script].split(":")
    if not (ROOT / f"{module.replace('.', '/')}.py").is_file():
        # findrl.report and findrl.evaluate_perception come with other branches' merges
        pytest.skip(f"{module} is not in this checkout")
    assert callable(getattr(importlib.import_module(module), func))


#: `python -m findrl.X` -> the findrl.cli module it runs (README, Makefile, scripts use them)
SHIMS = {
    "findrl.corpus.__main__": "findrl.cli.corpus",
    **{
        f"findrl.{t[len('findrl.cli.') : -len(':main')]}": t[: -len(":main")]
        for t in SCRIPTS.values()
    },
}
SHIMS.pop("findrl.corpus")


@pytest.mark.parametrize("shim", sorted(SHIMS))
def test_python_m_shims_run_the_cli_main(shim):
    # findrl/train.py etc.: a few lines that import findrl.cli's main and run it
    cli = importlib.import_module(SHIMS[shim])
    assert importlib.import_module(shim).main is cli.main
    source = (ROOT / f"{shim.replace('.', '/')}.py").read_text()
    assert len([line for line in source.splitlines() if line.strip()]) <= 16, shim


@pytest.mark.parametrize("script", HYDRA_APPS)
def test_hydra_apps_run_without_arguments(script, monkeypatch, capsys):
    # a console script calls main() with no arguments: Hydra reads sys.argv itself
    module, func = SCRIPTS[script].split(":")
    main = getattr(importlib.import_module(module), func)
    monkeypatch.setattr(sys, "argv", [script, "--cfg", "job", "logger=tensorboard"])
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    try:
        assert main() is None
    finally:  # Hydra's logging setup would keep writing to this test's captured stdout
        root.handlers[:], root.level = handlers, level
    out = capsys.readouterr().out
    assert "logger:\n  backend: tensorboard" in out and "task:" in out


def test_corpus_script_returns_an_exit_code(tmp_path):
    from findrl.cli.corpus import main

    out = tmp_path / "x.jsonl"
    assert main(["generate", "--trials", "3", "--out", str(out)]) == 0
    assert len(out.read_text().splitlines()) >= 3


# -- progress bars ------------------------------------------------------------------------------
def test_no_progress_bar_without_a_terminal(study_task, capsys, monkeypatch):
    monkeypatch.delenv("FINDRL_PROGRESS", raising=False)
    generate_corpus(study_task, SyntheticCorpusConfig(n_trials=4, seed=1))
    err = capsys.readouterr().err  # captured stderr is not a terminal
    assert "corpus:" not in err and "trial/s" not in err and "\r" not in err
    # the same loop with the bar forced on draws it, with its rate
    monkeypatch.setenv("FINDRL_PROGRESS", "1")
    generate_corpus(study_task, SyntheticCorpusConfig(n_trials=4, seed=1))
    err = capsys.readouterr().err
    assert "corpus:" in err and "/4 [" in err and "trial/s" in err


def test_progress_off_when_logging_is_quiet(monkeypatch):
    monkeypatch.delenv("FINDRL_PROGRESS", raising=False)
    findrl_log = logging.getLogger("findrl")
    before = findrl_log.level
    try:
        findrl_log.setLevel(logging.WARNING)
        assert progress_disabled() is True
        findrl_log.setLevel(logging.INFO)
        assert progress_disabled() is None  # tqdm decides: on where stderr is a terminal
        monkeypatch.setenv("FINDRL_PROGRESS", "0")
        assert progress_disabled() is True
    finally:
        findrl_log.setLevel(before)
