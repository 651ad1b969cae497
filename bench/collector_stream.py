"""Digest of a short seeded ``+experiment=dqn_warm`` run, and its wall time.

Prints one SHA-256 per artefact (DAgger's resume state: its aggregate, weights and random
streams; warmup.pt, best.pt, final.pt weights; DQN's replay memory and counters; the CSV
curves), so that two versions of the roll-out code (e.g. the hand-written loops and the
TorchRL ``Collector`` ones) can be compared draw for draw, and the median wall time of the
runs. Usage::

    PYTHONPATH=$PWD python bench/collector_stream.py [--repeats 3] [extra overrides...]
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import tempfile
import time
from pathlib import Path

import torch

from findrl.cli import train
from findrl.config import compose

SMALL = [
    "agent.dagger.iterations=3",
    "agent.dagger.warmup_iteration=2",
    "agent.dagger.episodes_per_iteration=8",
    "agent.dqn.episodes=400",
    "agent.dqn.eval_every=200",
    "agent.dqn.learning_starts=300",
    "trainer.eval_episodes=200",
    "trainer.tensorboard=false",
    "corpus.n_trials=60",
    "trainer.threads=1",
]


def _hash_obj(h: hashlib._Hash, obj: object) -> None:
    if isinstance(obj, torch.Tensor):
        t = obj.detach().contiguous().cpu()
        h.update(str((t.dtype, tuple(t.shape))).encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    elif isinstance(obj, dict):
        for k in sorted(obj, key=str):
            h.update(str(k).encode())
            _hash_obj(h, obj[k])
    elif isinstance(obj, list | tuple):
        for v in obj:
            _hash_obj(h, v)
    else:
        h.update(repr(obj).encode())


def digest(obj: object) -> str:
    h = hashlib.sha256()
    _hash_obj(h, obj)
    return h.hexdigest()[:16]


def run_once(
    out: Path, overrides: list[str], experiment: str = "dqn_warm"
) -> tuple[float, dict[str, str]]:
    t0 = time.perf_counter()
    train.run(compose([f"+experiment={experiment}", *SMALL, *overrides]), out)
    wall = time.perf_counter() - t0
    d: dict[str, str] = {}
    if (out / "dagger_state.pt").exists():
        dag = torch.load(out / "dagger_state.pt", weights_only=True)
        d["dagger.aggregate"] = digest([dag["data_obs"], dag["data_act"]])
        d["dagger.net"] = digest(dag["net"])
        d["dagger.rng"] = digest([dag["gen"], dag["env_rng"], dag["torch_rng"]])
    for name in ("warmup.pt", "best.pt", "final.pt"):
        if (out / name).exists():
            d[name] = digest(torch.load(out / name, weights_only=True)["state_dict"])
    dqn = torch.load(out / "dqn_state.pt", weights_only=True)
    st = dqn["rb"]["_storage"]  # what is stored: rows past _len are uninitialised memory
    d["dqn.rb"] = digest({k: v[: st["_len"]] for k, v in st["_storage"].items()})
    d["dqn.counters"] = str(dqn["counters"])
    d["dqn.rng"] = digest([dqn["env_rng"], dqn["torch_rng"]])
    md = (out / "results.md").read_text().splitlines()
    d["timings"] = next((x for x in md if x.startswith("Timings (s)")), "?")
    for csv in ("dagger.csv", "dqn.csv"):
        if not (out / csv).exists():
            continue
        lines = (out / csv).read_text().splitlines()
        d[csv] = hashlib.sha256("\n".join(lines).encode()).hexdigest()[:16]
    return wall, d


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--experiment", default="dqn_warm", help="dqn_warm or dqn_cold")
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    walls, digests = [], []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            wall, d = run_once(Path(tmp), args.overrides, args.experiment)
        walls.append(wall)
        digests.append(d)
    for k, v in digests[0].items():
        same = all(x[k] == v for x in digests)
        tail = "" if same or k == "timings" else "  (differs between repeats!)"
        print(f"{k:18s} {v}{tail}")
    print(f"wall s: median {statistics.median(walls):.2f} over {len(walls)} ({walls})")


if __name__ == "__main__":
    main()
