#!/usr/bin/env bash
# The benchmark suite: the MAGiSt3R paper's configurations on many generated
# scenes and several noise seeds of the simulated source, every ground-truth
# agent scored (coverage next to the joint ATE), mean +- standard deviation.
#
#   bash scripts/bench_suite.sh [--tier quick|full] [--split tuning|evaluation] [--work DIR]
#                               [--preset vggt-like|mild|hard] [--types replica,aria,apartment4,office8]
#                               [--configs points,joint,...] [--extra "RUN OPTIONS"] [--scenes DIR]
#                               [--resume RESULTS.jsonl] [--only-scenes "101 102"] [--only-sources "11"]
# --extra adds options to every `magist3r run` (threshold sweeps on the tuning
# split: scripts/tune_linking.sh); --scenes shares generated scenes between
# work folders. --resume takes the rows of an earlier results.jsonl (the
# full tier takes longer than a working day here: its rows so far are kept in
# docs/suite/) as done runs; each row names the binary's commit. --only-scenes
# and --only-sources run a subset of the split's seeds (a part of the full
# tier now, the rest later with --resume).
#
# Scene seeds are split once and for all (docs/benchmarks.md, "Seeds"):
#   tuning     scene seeds 1-5,     source seeds 1-3   (tests and threshold choices;
#              scene seeds 6-10 too, run only when --only-scenes names them)
#   evaluation scene seeds 101-105, source seeds 11-13 (the tables, nothing else)
# Tiers:
#   quick  2 scenes x 2 source seeds per scene type, 200 frames, 256x144
#          (aria-like 192x192), configurations without `ricp`, the final-RICP
#          baseline at 10000 feature points: under an hour on 2 cores
#   full   5 scenes x 3 source seeds, 600 frames, the presets' resolutions
#          (replica-like at half size), every configuration
# Scene types: replica-like (1 room, 2 agents), aria-like (3 rooms, 3 agents),
# apartment4 (4 rooms, 4 agents), office8 (office, 4 zones, 8 agents); every
# one with --view-overlap (0.4, aria-like 0.35) so that the agents meet: the
# generator keeps their co-visibility graph connected (overlap.json).
# Configurations: points, joint (the joint estimate, falling back to the
# feature matches' where it fails: --joint-fallback-points, on by default
# since 2026-12-25; add --extra "--joint-fallback-points false" for the
# paper's joint merge), ricp (full tier), points without the pose
# graph, each agent alone then RICP (the paper's baseline), single agent
# (--no-fusion: every agent in its own frame, scored with its own alignment);
# on request (--configs magma) MAGMA as the inter-agent merge with the shipped
# magma-tiny.
#
# Writes WORK/results.jsonl (one line per run), WORK/suite.md (the tables) and
# WORK/spread.svg (joint ATE of every run, per configuration and scene type).
# A run that fails or passes its time limit is a row with coverage 0.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${MAGIST3R_BIN:-$PWD/build/magist3r}
TIER=quick SPLIT=evaluation W="" PRESET=vggt-like TYPE_LIST=replica,aria,apartment4,office8
CONFIG_LIST="" EXTRA="" SCENES="" RESUME="" ONLY_SCENES="" ONLY_SOURCES=""
while (($#)); do
  case "$1" in
    --tier) TIER=$2; shift 2 ;;
    --split) SPLIT=$2; shift 2 ;;
    --work) W=$2; shift 2 ;;
    --preset) PRESET=$2; shift 2 ;;
    --types) TYPE_LIST=$2; shift 2 ;;
    --configs) CONFIG_LIST=$2; shift 2 ;;
    --extra) EXTRA=$2; shift 2 ;;
    --scenes) SCENES=$2; shift 2 ;;
    --resume) RESUME=$2; shift 2 ;;
    --only-scenes) ONLY_SCENES=$2; shift 2 ;;
    --only-sources) ONLY_SOURCES=$2; shift 2 ;;
    *) echo "bench_suite.sh: unknown argument '$1' (see the header of $0)" >&2; exit 2 ;;
  esac
done
case "$TIER" in quick|full) ;; *) echo "bench_suite.sh: --tier must be quick or full, got '$TIER'" >&2; exit 2 ;; esac
case "$SPLIT" in
  # The tuning split's scene seeds 6-10 are there for --only-scenes: more
  # scenes to choose on, never run by default.
  tuning) SCENE_SEEDS=(1 2 3 4 5); SOURCE_SEEDS=(1 2 3); SPLIT_SCENES=(1 2 3 4 5 6 7 8 9 10) ;;
  evaluation) SCENE_SEEDS=(101 102 103 104 105); SOURCE_SEEDS=(11 12 13); SPLIT_SCENES=("${SCENE_SEEDS[@]}") ;;
  *) echo "bench_suite.sh: --split must be tuning or evaluation, got '$SPLIT'" >&2; exit 2 ;;
esac
W=${W:-/tmp/magist3r_suite_${TIER}_${SPLIT}}
mkdir -p "$W"
if [ "$TIER" = quick ]; then
  SCENE_SEEDS=("${SCENE_SEEDS[@]:0:2}"); SOURCE_SEEDS=("${SOURCE_SEEDS[@]:0:2}")
  FRAMES=200; LIMIT=900; RICP_POINTS=10000
  CONFIGS=(points joint nopgo final_ricp single)
else
  FRAMES=600; LIMIT=3600; RICP_POINTS=50000
  CONFIGS=(points joint ricp nopgo final_ricp single)
fi
# A subset of the split's seeds (each must belong to the split).
subset() {  # option "wanted" allowed...
  local opt=$1 wanted=$2 w a ok out=()
  shift 2
  for w in $wanted; do
    ok=0
    for a in "$@"; do [ "$w" = "$a" ] && ok=1; done
    [ $ok = 1 ] || { echo "bench_suite.sh: $opt: seed $w is not in the $SPLIT split's ($*)" >&2; exit 2; }
    out+=("$w")
  done
  echo "${out[@]}"
}
if [ -n "$ONLY_SCENES" ]; then
  sel=$(subset --only-scenes "$ONLY_SCENES" "${SPLIT_SCENES[@]}") || exit 2
  read -r -a SCENE_SEEDS <<<"$sel"
fi
if [ -n "$ONLY_SOURCES" ]; then
  sel=$(subset --only-sources "$ONLY_SOURCES" "${SOURCE_SEEDS[@]}") || exit 2
  read -r -a SOURCE_SEEDS <<<"$sel"
fi
if [ -n "$CONFIG_LIST" ]; then
  IFS=, read -r -a CONFIGS <<<"$CONFIG_LIST"
  for c in "${CONFIGS[@]}"; do
    case "$c" in points|joint|ricp|nopgo|final_ricp|single|magma) ;; *) echo "bench_suite.sh: --configs: unknown configuration '$c'" >&2; exit 2 ;; esac
  done
fi
SCENES=${SCENES:-$W/scenes}
IFS=, read -r -a TYPES <<<"$TYPE_LIST"
for t in "${TYPES[@]}"; do
  case "$t" in replica|aria|apartment4|office8) ;; *) echo "bench_suite.sh: --types: unknown scene type '$t' (expected replica, aria, apartment4, office8)" >&2; exit 2 ;; esac
done

simulate() {  # type seed dir
  local t=$1 seed=$2 dir=$3 size=()
  [ -f "$dir/gt_points.ply" ] && return 0
  case "$t" in
    replica)
      if [ "$TIER" = quick ]; then size=(--width 256 --height 144 --focal 128); else size=(--width 600 --height 340 --focal 300); fi
      "$BIN" simulate --preset replica-like "${size[@]}" --frames $FRAMES --view-overlap 0.4 --seed "$seed" --quiet --out "$dir" ;;
    aria)
      if [ "$TIER" = quick ]; then size=(--width 192 --height 192 --focal 105); fi
      "$BIN" simulate --preset aria-like "${size[@]}" --frames $FRAMES --view-overlap 0.35 --seed "$seed" --quiet --out "$dir" ;;
    apartment4)
      if [ "$TIER" = quick ]; then size=(--width 256 --height 144); else size=(--width 512 --height 288); fi
      "$BIN" simulate --scene apartment --rooms 4 --agents 4 "${size[@]}" --frames $FRAMES --view-overlap 0.4 \
        --seed "$seed" --quiet --out "$dir" ;;
    office8)
      if [ "$TIER" = quick ]; then size=(--width 256 --height 144); else size=(--width 512 --height 288); fi
      "$BIN" simulate --scene office --rooms 4 --agents 8 "${size[@]}" --frames $FRAMES --view-overlap 0.4 \
        --seed "$seed" --quiet --out "$dir" ;;
  esac >"$dir.sim.log" 2>&1
}

flags() {  # config
  case "$1" in
    points) echo "--merge points" ;;
    joint) echo "--merge joint" ;;
    ricp) echo "--merge ricp" ;;
    nopgo) echo "--merge points --no-pgo" ;;
    final_ricp) echo "--final-ricp --final-ricp-max-points $RICP_POINTS" ;;
    single) echo "--no-fusion" ;;
    # MAGMA as the inter-agent merge with the shipped magma-tiny and its dev
    # backbones (README, "Training MAGMA"); only with --configs magma.
    magma) echo "--merge magma --magma-weights data/magma/magma_tiny.safetensors --magma-config data/magma/magma_tiny.json \
      --magma-refs 6 --magma-views 6 --vggt-omega-weights data/vggt_omega/parity/dev.safetensors \
      --vggt-omega-config data/vggt_omega/parity/dev.json --salad-weights data/salad/parity/dev.safetensors \
      --salad-config data/salad/parity/dev.json --backbone-resolution 224" ;;
  esac
}

one_run() {  # type scene_seed source_seed config
  local t=$1 ss=$2 src=$3 c=$4
  local scene="$SCENES/${t}_$ss" out="$W/runs/${t}_${ss}_${src}_$c"
  [ -f "$out/done.json" ] && return 0
  rm -rf "$out"
  mkdir -p "$W/runs"
  local rc=0 start end
  start=$(date +%s.%N)
  # shellcheck disable=SC2046
  timeout "$LIMIT" "$BIN" run --dataset "$scene" --out "$out" --quiet --seed "$src" --sim-preset "$PRESET" \
    $(flags "$c") $EXTRA >"$out.log" 2>&1 || rc=$?
  end=$(date +%s.%N)
  python3 - "$out" "$t" "$ss" "$src" "$c" "$rc" "$start" "$end" <<'PY'
import json, os, sys
out, t, ss, src, c, rc, start, end = sys.argv[1:]
row = {"type": t, "scene_seed": int(ss), "source_seed": int(src), "config": c, "rc": int(rc),
       "wall_s": float(end) - float(start), "commit": os.environ.get("SUITE_COMMIT", "unknown"),
       "tier": os.environ.get("SUITE_TIER"), "preset": os.environ.get("SUITE_PRESET"),
       "extra": os.environ.get("SUITE_EXTRA", "")}
try:
    m = json.load(open(os.path.join(out, "metrics.json")))
    r = json.load(open(os.path.join(out, "run.json")))
    row["coverage"] = m["coverage"]["team"]
    row["agents"] = len(m["coverage"]["agents"])
    row["agents_in_world"] = sum(1 for a in m["coverage"]["agents"] if a["in_world"])
    # The share of frames of agents the ground truth links to agent_0 (None: unknown).
    row["linkable_bound"] = (m["coverage"].get("linkable_bound") or {}).get("bound")
    row["joint_ate_cm"] = m["joint"]["ate_rmse_cm"] if m.get("joint") else None
    row["per_agent_ate_cm"] = [a["ate_rmse_cm"] for a in m["agents"]]
    # Parts outside the world frame, each with its own alignment (for the
    # single-agent configuration: every agent but the first).
    row["parts_ate_cm"] = [p["ate_rmse_cm"] for p in m.get("parts", [])]
    rec = m.get("reconstruction") or {}
    row["accuracy_cm"] = rec.get("accuracy_cm")
    row["completeness_cm"] = rec.get("completeness_cm")
    row["fscore"] = rec.get("fscore")
    row["fps"] = r.get("frames_per_second")
    loops = (m.get("loops") or {}).get("inter_agent")
    if loops:
        row["loop_precision"] = loops["precision"]
        row["loop_recall"] = loops["recall"]
        # Per pair of agents with a true loop: [true loops, found].
        row["loop_pairs"] = [[p["true_loops"], p["true_positives"]] for p in loops.get("by_agent_pair", [])
                             if p["true_loops"] > 0]
    # The same with a pair of submaps a true loop when any frames of their
    # windows (first, key, last) overlap: loops found on views other than the
    # keyframes (--loop-views) count as true here.
    wloops = (m.get("loops") or {}).get("inter_agent_windows")
    if wloops:
        row["loop_precision_windows"] = wloops["precision"]
        row["loop_recall_windows"] = wloops["recall"]
        row["loop_pairs_windows"] = [[p["true_loops"], p["true_positives"]] for p in wloops.get("by_agent_pair", [])
                                     if p["true_loops"] > 0]
except Exception as e:  # a failed or timed-out run: nothing in the world frame
    row["coverage"] = 0.0
    row["error"] = str(e)[:200]
json.dump(row, open(os.path.join(out, "done.json") if os.path.isdir(out) else out + ".done.json", "w"))
print(json.dumps(row))
PY
}

# The commit the binary was built from (MAGIST3R_BIN beside a COMMIT file, else this checkout's HEAD).
if [ -f "$(dirname "$BIN")/COMMIT" ]; then SUITE_COMMIT=$(cat "$(dirname "$BIN")/COMMIT")
else SUITE_COMMIT=$(git rev-parse --short HEAD 2>/dev/null || echo unknown); fi
export SUITE_COMMIT SUITE_TIER=$TIER SUITE_PRESET=$PRESET SUITE_EXTRA=$EXTRA
echo "bench_suite: tier $TIER, split $SPLIT, preset $PRESET, work $W${EXTRA:+, extra: $EXTRA}" >&2
mkdir -p "$SCENES"
for t in "${TYPES[@]}"; do
  for ss in "${SCENE_SEEDS[@]}"; do simulate "$t" "$ss" "$SCENES/${t}_$ss" || echo "simulate $t $ss failed" >&2; done
done
jobs_file="$W/jobs.txt"
: >"$jobs_file"
for t in "${TYPES[@]}"; do
  for ss in "${SCENE_SEEDS[@]}"; do
    for src in "${SOURCE_SEEDS[@]}"; do
      for c in "${CONFIGS[@]}"; do echo "$t $ss $src $c" >>"$jobs_file"; done
    done
  done
done
if [ -n "$RESUME" ]; then
  [ -f "$RESUME" ] || { echo "bench_suite.sh: --resume: no such file: $RESUME" >&2; exit 2; }
  mkdir -p "$W/runs"
  python3 - "$RESUME" "$W/runs" "$TIER" "$PRESET" "$EXTRA" "$jobs_file" <<'PY'
import json, os, sys
path, runs, tier, preset, extra, jobs = sys.argv[1:]
# Only this invocation's runs (its types, seeds and configurations).
wanted = {"_".join(line.split()) for line in open(jobs) if line.strip()}
n = 0
for i, line in enumerate(open(path), 1):
    if not line.strip():
        continue
    try:
        row = json.loads(line)
        key = f"{row['type']}_{row['scene_seed']}_{row['source_seed']}_{row['config']}"
    except (ValueError, KeyError) as e:
        sys.exit(f"bench_suite.sh: --resume {path}, line {i}: not a suite row ({e})")
    # Rows of another tier, preset or --extra are not this suite's runs.
    if row.get("tier", tier) != tier or row.get("preset", preset) != preset or row.get("extra", "") != extra:
        continue
    if key not in wanted:
        continue
    d = os.path.join(runs, key)
    if os.path.exists(os.path.join(d, "done.json")):
        continue
    os.makedirs(d, exist_ok=True)
    json.dump(row, open(os.path.join(d, "done.json"), "w"))
    n += 1
print(f"bench_suite: {n} runs taken from {path}", file=sys.stderr)
PY
fi
total=$(wc -l <"$jobs_file")
n=0
t0=$(date +%s)
while read -r t ss src c; do
  n=$((n + 1))
  one_run "$t" "$ss" "$src" "$c" >/dev/null
  printf '\rbench_suite: %d/%d runs, %d s' "$n" "$total" $(($(date +%s) - t0)) >&2
done <"$jobs_file"
echo >&2
# (nullglob: no "*.done.json" of failed runs is no error under pipefail)
shopt -s nullglob
done_files=("$W"/runs/*/done.json "$W"/runs/*.done.json)
shopt -u nullglob
cat "${done_files[@]}" | python3 -c '
import sys
for line in sys.stdin.read().replace("}{", "}\n{").splitlines():
    if line.strip(): print(line)' >"$W/results.jsonl"
python3 scripts/bench_suite_report.py "$W/results.jsonl" "$W/suite.md" "$W/spread.svg" \
  "tier $TIER, split $SPLIT, preset $PRESET, $(nproc) cores${EXTRA:+, extra: $EXTRA}"
echo "bench_suite: wrote $W/results.jsonl, $W/suite.md, $W/spread.svg ($(($(date +%s) - t0)) s)" >&2
