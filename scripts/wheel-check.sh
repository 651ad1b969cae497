#!/usr/bin/env bash
# CI step: build findrl's wheel, install it into a fresh venv outside the checkout, and run
# short jobs through its console scripts from another folder, so the package works without
# the repository (configs inside the package, entry points declared).
#
# The fresh venv reuses the project venv's dependencies (torch, torchrl, ...) through a .pth
# line instead of downloading them again: only findrl itself comes from the wheel, and the
# script checks that `import findrl` and its configs resolve inside the new venv.
#
#   scripts/wheel-check.sh                   # with .venv/bin/python (what `make test` set up)
#   PYTHON=/path/to/python scripts/wheel-check.sh
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="${PYTHON:-$repo/.venv/bin/python}"
[ -x "$py" ] || { echo "wheel-check: no python at $py (run make install, or set PYTHON)" >&2; exit 2; }
work="$(mktemp -d "${TMPDIR:-/tmp}/findrl-wheel-check.XXXXXX")"
trap 'rm -rf "$work"' EXIT
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 FINDRL_CACHE="$work/cache"
unset FINDRL_CONF
t0=$SECONDS

# 1. the wheel, built from a copy of the tracked and new files (no stale build/ in the checkout)
mkdir "$work/src"
(cd "$repo" && git ls-files -z --cached --others --exclude-standard | xargs -0 tar -cf - 2>/dev/null) |
    tar -xf - -C "$work/src"
"$py" -m pip wheel --quiet --no-deps --no-build-isolation --no-index -w "$work/dist" "$work/src"
wheel="$(ls "$work"/dist/findrl-*.whl)"
echo "wheel-check: built $(basename "$wheel") ($(du -k "$wheel" | cut -f1) KiB)"
"$py" - "$wheel" <<'PY'
import sys, zipfile
from pathlib import Path
names = set(zipfile.ZipFile(sys.argv[1]).namelist())
need = ["findrl/conf/config.yaml", "findrl/conf/task/find_study.yaml",
        "findrl/conf/experiment/hbatn.yaml", "findrl/data/perception_profile_find_study_text.json",
        "findrl/data/grammar/eld.yaml", "findrl/data/grammar/hel.yaml",
        "findrl/data/grammar/frames.yaml", "findrl/data/grammar/lexicon.yaml",
        "findrl/data/persona_words.yaml"]
missing = [n for n in need if n not in names]
assert not missing, f"wheel lacks {missing}"
assert not any(n.startswith("conf/") for n in names), "conf/ outside the package"
print(f"wheel-check: {sum(n.startswith('findrl/conf/') for n in names)} config files in findrl/conf/")
PY

# 2. a fresh venv outside the checkout; the project venv's packages through a .pth line
"$py" -m venv "$work/venv"
vpy="$work/venv/bin/python"
deps="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
own="$("$vpy" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
echo "$deps" > "$own/findrl-wheel-check-deps.pth"
"$vpy" -m pip install --quiet --no-deps --no-index "$wheel"

# 3. short jobs from another folder
mkdir "$work/run" && cd "$work/run"
"$vpy" - "$work/venv" <<'PY'
import sys
import findrl
from findrl.paths import CONF_DIR
venv = sys.argv[1]
assert findrl.__file__.startswith(venv), f"findrl imported from {findrl.__file__}, not the wheel"
assert str(CONF_DIR).startswith(venv) and (CONF_DIR / "config.yaml").is_file(), CONF_DIR
print(f"wheel-check: findrl from {findrl.__file__}, configs in {CONF_DIR}")
PY
bin="$work/venv/bin"
"$bin/findrl-corpus" generate --trials 5 --out x.jsonl
"$bin/findrl-corpus" validate x.jsonl
[ "$(wc -l < x.jsonl)" -ge 5 ] || { echo "wheel-check: x.jsonl has too few trials" >&2; exit 1; }
"$bin/findrl-train" +experiment=hbatn trainer.eval_episodes=50 corpus.n_trials=30 \
    trainer.threads=1 hydra.run.dir=train-run > train.log 2>&1 ||
    { tail -n 40 train.log >&2; echo "wheel-check: findrl-train failed" >&2; exit 1; }
grep -E "findrl.train.*(hbatn|expert|random): score .*success" train.log ||
    { tail -n 20 train.log >&2; echo "wheel-check: no result line in train.log" >&2; exit 1; }
for f in results.md results.json; do
    [ -s "train-run/$f" ] || { echo "wheel-check: findrl-train wrote no train-run/$f" >&2; exit 1; }
done
for s in findrl-evaluate findrl-interact findrl-user-study findrl-train-simulator \
    findrl-train-da-classifier findrl-calibrate-errors findrl-report findrl-evaluate-perception; do
    [ -x "$bin/$s" ] || { echo "wheel-check: no console script $s" >&2; exit 1; }
done
echo "wheel-check: ok in $((SECONDS - t0)) s"
