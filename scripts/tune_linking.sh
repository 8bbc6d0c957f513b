#!/usr/bin/env bash
# Threshold choices on the TUNING split only (docs/benchmarks.md, "Seeds"):
# runs the quick tier of the benchmark suite on the tuning scenes for each
# variant of the linking and merging thresholds, and prints one line per
# variant: team coverage and joint ATE (mean +- std over scenes and source
# seeds), agents in the world frame. The defaults in the code are chosen from
# this table; the evaluation split is never used here.
#
#   bash scripts/tune_linking.sh [--types replica,aria] [--work DIR] [VARIANT ...]
# A VARIANT is a quoted list of `magist3r run` options, e.g. "--merge-max-rms 0.15".
set -euo pipefail
cd "$(dirname "$0")/.."
TYPES=replica,aria W=/tmp/magist3r_tune
while (($#)); do
  case "$1" in
    --types) TYPES=$2; shift 2 ;;
    --work) W=$2; shift 2 ;;
    *) break ;;
  esac
done
VARIANTS=("$@")
[ ${#VARIANTS[@]} -gt 0 ] || VARIANTS=("")
mkdir -p "$W"
i=0
for v in "${VARIANTS[@]}"; do
  i=$((i + 1))
  bash scripts/bench_suite.sh --tier quick --split tuning --types "$TYPES" --configs points \
    --scenes "$W/scenes" --work "$W/v$i" --extra "$v" >/dev/null 2>"$W/v$i.log" || true
  python3 - "$W/v$i/results.jsonl" "${v:-(defaults)}" <<'PY'
import json, statistics as st, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
def ms(xs):
    xs = [x for x in xs if x is not None]
    if not xs: return "-"
    return f"{st.mean(xs):.3f} +- {st.stdev(xs) if len(xs) > 1 else 0:.3f}"
cov = [r.get("coverage", 0) for r in rows]
ate = [r.get("joint_ate_cm") for r in rows]
inw = sum(r.get("agents_in_world", 0) for r in rows)
agents = sum(r.get("agents", 0) for r in rows)
print(f"{sys.argv[2]:60s} runs {len(rows):2d}  coverage {ms(cov)}  joint ATE cm {ms(ate)}  agents in world {inw}/{agents}")
PY
done
