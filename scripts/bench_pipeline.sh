#!/usr/bin/env bash
# Pipeline benchmarks on generated scenes: per-agent and multi-agent accuracy
# for each strategy, frames per second, and scaling with the number of
# agents. Prints Markdown tables (the ones in docs/benchmarks.md).
#   bash scripts/bench_pipeline.sh [WORK_DIR]    (default /tmp/magist3r_bench)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${MAGIST3R_BIN:-build/magist3r}
W=${1:-/tmp/magist3r_bench}
mkdir -p "$W"

scene() {  # name rooms agents frames overlap seed
  [ -f "$W/$1/gt_points.ply" ] || "$BIN" simulate --scene apartment --rooms "$2" --agents "$3" \
    --frames "$4" --overlap "$5" --seed "$6" --width 320 --height 180 --out "$W/$1" >/dev/null 2>&1
}

# metrics RUN_DIR AGENTS: "ate_joint acc comp fscore fps" from metrics.json/run.json
metrics() {
  python3 - "$1" <<'PY'
import json, sys
d = sys.argv[1]
m = json.load(open(d + "/metrics.json")); r = json.load(open(d + "/run.json"))
rec = m.get("reconstruction") or {}
per = " / ".join("%.2f" % a["ate_rmse_cm"] for a in m["agents"])
comps = len(r["server"]["components"]) if "server" in r else "-"
print("%s | %.2f | %.2f | %.2f | %.1f%% | %.1f | %s" % (per, m["joint"]["ate_rmse_cm"],
      rec.get("accuracy_cm", 0), rec.get("completeness_cm", 0), 100 * rec.get("fscore", 0),
      r["frames_per_second"], comps))
PY
}

run() {  # scene out args...
  local s=$1 o=$2; shift 2
  rm -rf "$W/$o"
  "$BIN" run --dataset "$W/$s" --out "$W/$o" --quiet "$@" >"$W/$o.log" 2>&1
  "$BIN" eval --gt "$W/$s" --est "$W/$o" >/dev/null 2>&1
  metrics "$W/$o"
}

scene one_room 1 2 600 0.6 21
scene three_rooms 3 2 600 0.6 5
echo "| scene | agents | source | merge | ATE sim3 per agent (cm) | joint ATE (cm) | accuracy (cm) | completeness (cm) | F-score @2cm | frames/s | components |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for s in one_room three_rooms; do
  echo "| $s | agent_0 | simulated | overlap | $(run $s ${s}_a0_sim_overlap --agents agent_0 --no-fusion) |"
  echo "| $s | agent_0 | simulated | ricp | $(run $s ${s}_a0_sim_ricp --agents agent_0 --no-fusion --align ricp) |"
  echo "| $s | agent_0 | rgbd | overlap | $(run $s ${s}_a0_rgbd_overlap --agents agent_0 --no-fusion --source rgbd) |"
  echo "| $s | all | simulated | points + PGO | $(run $s ${s}_sim_points) |"
  echo "| $s | all | simulated | points, no PGO | $(run $s ${s}_sim_points_nopgo --no-pgo) |"
  echo "| $s | all | simulated | ricp + PGO | $(run $s ${s}_sim_ricp --merge ricp) |"
  echo "| $s | all | simulated | each alone, then RICP (baseline) | $(run $s ${s}_sim_final_ricp --final-ricp) |"
  echo "| $s | all | rgbd | points + PGO | $(run $s ${s}_rgbd_points --source rgbd) |"
done

echo
echo "| agents | frames each | frames/s (all agents) | peak memory (MiB) | components | inter-agent loops |"
echo "| --- | --- | --- | --- | --- | --- |"
for n in 2 3 4 8; do
  scene scale_$n 4 $n 300 0.5 31
  rm -rf "$W/scale_${n}_run"
  "$BIN" run --dataset "$W/scale_$n" --out "$W/scale_${n}_run" --quiet >"$W/scale_$n.log" 2>&1
  python3 - "$W/scale_${n}_run" "$n" <<'PY'
import json, sys
r = json.load(open(sys.argv[1] + "/run.json"))
print("| %s | 300 | %.1f | %.0f | %d | %d |" % (sys.argv[2], r["frames_per_second"], r["peak_rss_bytes"] / 2**20,
      len(r["server"]["components"]), r["server"]["accepted_inter_agent"]))
PY
done
