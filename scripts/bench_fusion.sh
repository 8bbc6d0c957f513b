#!/usr/bin/env bash
# Multi-agent fusion benchmark, the MAGiSt3R paper's tables on generated
# scenes: per-agent and joint ATE, accuracy, completeness, F-score, frames per
# second, components and loop precision/recall, for each inter-agent merge
# strategy with and without the pose graph, and the paper's baseline (each
# agent alone, then RICP between the final agent maps).
#   bash scripts/bench_fusion.sh [WORK_DIR]    (default /tmp/magist3r_fusion)
# Prints Markdown tables (the ones in docs/benchmarks.md, "Multi-agent fusion").
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${MAGIST3R_BIN:-build/magist3r}
W=${1:-/tmp/magist3r_fusion}
mkdir -p "$W"

# replica-like: the preset at half resolution (600x340, f = 300, the same field
# of view; the simulated source predicts at 518 wide either way), 2 agents.
# aria-like: the preset as it is (3 agents, 512x512, f = 280, head-worn motion).
[ -f "$W/replica_like/gt_points.ply" ] || "$BIN" simulate --preset replica-like --width 600 \
  --height 340 --focal 300 --frames 600 --overlap 0.6 --seed 3 --quiet --out "$W/replica_like" \
  >"$W/replica_like.sim.log" 2>&1
[ -f "$W/aria_like/gt_points.ply" ] || "$BIN" simulate --preset aria-like --frames 600 \
  --overlap 0.6 --seed 5 --quiet --out "$W/aria_like" >"$W/aria_like.sim.log" 2>&1

# One row from RUN/metrics.json and RUN/run.json.
row() {
  python3 - "$1" <<'PY'
import json, sys
d = sys.argv[1]
m = json.load(open(d + "/metrics.json")); r = json.load(open(d + "/run.json"))
rec = m.get("reconstruction") or {}
per = " / ".join("%.2f" % a["ate_rmse_cm"] for a in m["agents"])
server = r.get("server")
comps = str(len(server["components"])) if server else "-"
inter = str(server["accepted_inter_agent"]) if server else "-"
loops = (m.get("loops") or {}).get("inter_agent")
pr = "%.0f%% / %.0f%%" % (100 * loops["precision"], 100 * loops["recall"]) if loops else "-"
print("%s | %.2f | %.2f | %.2f | %.1f%% | %.1f | %s | %s | %s" % (
    per, m["joint"]["ate_rmse_cm"], rec.get("accuracy_cm", 0), rec.get("completeness_cm", 0),
    100 * rec.get("fscore", 0), r["frames_per_second"], comps, inter, pr))
PY
}

run() {  # scene name args...
  local s=$1 n=$2; shift 2
  local o="$W/${s}_$n"
  rm -rf "$o"
  "$BIN" run --dataset "$W/$s" --out "$o" --quiet "$@" >"$o.log" 2>&1
  # Agents outside the world frame have no <agent>.tum: evaluate those in it.
  "$BIN" eval --gt "$W/$s" --est "$o" >"$o.eval" 2>&1
  row "$o"
}

echo "| scene | merge | pose graph | ATE per agent (cm) | joint ATE (cm) | accuracy (cm) | completeness (cm) | F-score @2cm | frames/s | components | inter-agent loops | loop precision / recall |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for s in replica_like aria_like; do
  echo "| $s | points | yes | $(run $s points) |"
  echo "| $s | points | no | $(run $s points_nopgo --no-pgo) |"
  echo "| $s | joint | yes | $(run $s joint --merge joint) |"
  echo "| $s | joint | no | $(run $s joint_nopgo --merge joint --no-pgo) |"
  echo "| $s | ricp | yes | $(run $s ricp --merge ricp) |"
  echo "| $s | each alone, then RICP (baseline) | - | $(run $s final_ricp --final-ricp) |"
done
