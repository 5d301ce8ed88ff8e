#!/usr/bin/env bash
# usage: benchmarks/check_logs.sh BASELINE_DIR OUT_DIR [--set KEY=VALUE ...]
# Runs the six scenarios of issue 22's bit-identity check (3 s each, PyBullet) into OUT_DIR and
# compares each log with BASELINE_DIR/<scenario>/run.h5 (benchmarks/compare_logs.py). Extra
# arguments go to every run: a baseline made before issue 21 needs --set plant.joint_damping=0
# (the plant then had none).
set -u
base=$1; out=$2; shift 2; rc=0
mkdir -p "$out"
here=$(cd "$(dirname "$0")" && pwd)
for s in nava_two_feet nava_one_foot ramv_rav_modes push_forward ramv_foot_roll stand; do
  balancectl run "$here/../scenarios/$s.yaml" --set duration=3 "$@" --out "$out/$s/run.h5" > "$out/$s.out" 2>&1 || true
  python "$here/compare_logs.py" "$base/$s/run.h5" "$out/$s/run.h5" || rc=1
done
exit $rc
