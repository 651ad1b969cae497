"""Bad HEL policy checkpoints: each is a CheckpointError naming the file and the mismatch."""

from __future__ import annotations

import pickle

import pytest
import torch

from findrl.modules.qnet import (
    CHECKPOINT_FORMAT,
    CheckpointError,
    HelQNetwork,
    HelQNetworkConfig,
    load_qnet,
    qnet_checkpoint,
)


@pytest.fixture(scope="module")
def pairs(study_task):
    return list(study_task.hel_pairs)


def _saved(tmp_path, obj, name="bad.pt"):
    path = tmp_path / name
    torch.save(obj, path)
    return path


def _ck(hel_pairs, study_task, **change):
    ck = qnet_checkpoint(HelQNetwork(30, len(hel_pairs)), hel_pairs, study_task.name)
    ck.update(change)
    return ck


def _nan_weights(pairs, study_task):
    ck = _ck(pairs, study_task)
    ck["state_dict"]["net.0.weight"][0, 0] = float("nan")
    return ck


def _wrong_width(pairs, study_task):
    ck = _ck(pairs, study_task)
    ck["state_dict"] = HelQNetwork(30, len(pairs), HelQNetworkConfig((32, 64))).state_dict()
    return ck


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p, t: {"format": "other/1"}, "format 'other/1', expected 'findrl.hel_qnet/1'"),
        (lambda p, t: [1, 2, 3], "format 'list'"),
        (lambda p, t: {"format": CHECKPOINT_FORMAT}, "a damaged header: task: missing"),
        (lambda p, t: _ck(p, t, obs_dim="30"), "obs_dim: str, expected int"),
        (
            lambda p, t: _ck(p, t, pairs=[list(x) for x in p[:-1]]),
            "action pairs: checkpoint 18, given 19",
        ),
        (lambda p, t: _ck(p, t, pairs=[list(x) for x in p[::-1]]), "(in another order)"),
        (lambda p, t: _ck(p, t, config={"hidden_sizes": [64]}), "agent.network.hidden_sizes"),
        (lambda p, t: _ck(p, t, config={"width": 3}), "network config {'width': 3}"),
        (_wrong_width, "weights do not fit the network: net.0.bias: checkpoint (32,)"),
        (_nan_weights, "not finite (NaN or inf): ['net.0.weight']"),
    ],
)
def test_bad_checkpoint_names_the_file_and_the_mismatch(tmp_path, pairs, study_task, make, message):
    path = _saved(tmp_path, make(pairs, study_task))
    with pytest.raises(CheckpointError) as e:
        load_qnet(path, pairs, study_task.name, 30)
    assert str(path) in str(e.value) and message in str(e.value), str(e.value)


def test_unreadable_files_are_checkpoint_errors(tmp_path, pairs, study_task):
    good = _saved(tmp_path, _ck(pairs, study_task), "good.pt")
    (tmp_path / "truncated.pt").write_bytes(good.read_bytes()[:100])
    (tmp_path / "empty.pt").write_bytes(b"")
    (tmp_path / "pickle.pt").write_bytes(pickle.dumps(CheckpointError("x"), protocol=2))
    for name in ("truncated.pt", "empty.pt", "pickle.pt"):
        with pytest.raises(CheckpointError, match=rf"{name}: not a readable checkpoint"):
            load_qnet(tmp_path / name, pairs, study_task.name, 30)
    with pytest.raises(CheckpointError, match="is a folder"):
        load_qnet(tmp_path, pairs, study_task.name, 30)
    with pytest.raises(FileNotFoundError, match="no HEL policy checkpoint"):
        load_qnet(tmp_path / "absent.pt", pairs, study_task.name, 30)
    net, _ = load_qnet(good, pairs, study_task.name, 30)  # the good one still loads
    assert all(torch.isfinite(p).all() for p in net.parameters())
