#!/usr/bin/env bash
# Build the wheel, install it into a fresh virtual environment and use it from a directory
# outside the repository, as a user who ran `pip install stbphd` would: `stbphd run`,
# `stbphd report` (the paper's values ship as package data), `stbphd reproduce --help`, and
# `stbphd samples` with the README's run of the grasp sample and its load file.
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
# the timing experiments' launcher is found as a Hydra plugin of the installed wheel
"$work/venv/bin/stbphd" run -m experiment=timing_table5 trials=2 repeat=0 world=ideal gamma=0,1 \
  progress=false hydra.sweep.dir=timing >timing.log 2>&1
grep -q "their trials in turns" timing.log   # (not in a pipe: grep -q would cut the run short)
"$work/venv/bin/stbphd" samples --out s >/dev/null   # the sample data ship in the wheel
"$work/venv/bin/stbphd" run source=recording recording.path=s/synthetic_grasp.csv load=s/load.yaml \
  progress=false hydra.run.dir=rec >/dev/null
echo "wheel check: ok (installed $(ls "$work"/dist), ran run, report, reproduce --help, a timing sweep in turns, samples and a sample recording outside the repo)"
