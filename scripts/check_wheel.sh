#!/usr/bin/env bash
# Build the wheel, install it into a fresh virtual environment and use it from a directory
# outside the repository, as a user who ran `pip install stbphd` would: `stbphd run`,
# `stbphd report` (the paper's values ship as package data) and `stbphd reproduce --help`.
#   scripts/check_wheel.sh            (CI runs it: .ci/run)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
py="${PYTHON:-python3}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$py" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --upgrade pip
"$work/venv/bin/python" -m pip wheel --quiet --no-deps --wheel-dir "$work/dist" "$repo"
"$work/venv/bin/python" -m pip install --quiet "$work"/dist/stbphd-*.whl
cd "$work"
mkdir elsewhere && cd elsewhere
"$work/venv/bin/stbphd" run experiment=table5 trials=2 progress=false hydra.run.dir=run
"$work/venv/bin/stbphd" report run --out rep
test -s rep/report.md && grep -q "paper" rep/table5.md && test -s rep/sweep_run.csv
"$work/venv/bin/stbphd" reproduce --help >/dev/null
echo "wheel check: ok (installed $(ls "$work"/dist), ran run, report and reproduce --help outside the repo)"
