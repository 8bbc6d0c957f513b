#!/usr/bin/env python3
"""Collect the parts scripts/device_check.sh wrote into one results file.

    python3 scripts/device_check_report.py PARTS_DIR OUT_JSON [--mode cuda|cpu]

PARTS_DIR holds steps.jsonl (one {"step", "rc", "seconds", "log"} per step),
machine.json, parity_<network>_<widths>_<autocast>.json (`magist3r parity --json`),
bench_<network>_<impl>.json (`magist3r <net>-bench --json` and the reference
scripts' --json) and frontend_<agents>.json (`magist3r frontend-bench --json`).
The format of OUT_JSON is described in docs/device_check.md. Standard library only.
"""
import glob
import json
import os
import sys

FORMAT = "magist3r-device-check/1"


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        return {"error": f"{os.path.basename(path)}: {e}"}


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    parts, out = sys.argv[1], sys.argv[2]
    mode = sys.argv[sys.argv.index("--mode") + 1] if "--mode" in sys.argv else "cuda"
    doc = {"format": FORMAT, "mode": mode, "machine": load(os.path.join(parts, "machine.json")), "steps": []}
    steps = os.path.join(parts, "steps.jsonl")
    if os.path.exists(steps):
        with open(steps) as f:
            doc["steps"] = [json.loads(line) for line in f if line.strip()]

    doc["parity"] = []
    for p in sorted(glob.glob(os.path.join(parts, "parity_*.json"))):
        _, network, widths, autocast = os.path.basename(p)[:-5].split("_", 3)
        r = load(p)
        r.update({"network": r.get("network", network), "widths": widths, "autocast": autocast})
        doc["parity"].append(r)

    doc["timing"] = []
    benches = {}
    for p in sorted(glob.glob(os.path.join(parts, "bench_*.json"))):
        _, network, impl = os.path.basename(p)[:-5].rsplit("_", 2)
        benches.setdefault(network, {})[impl] = load(p)
    for network, b in sorted(benches.items()):
        ours, ref = b.get("magist3r"), b.get("reference")
        row = {"network": network, "magist3r": ours, "reference": ref}
        if ours and ref and ours.get("best_s") and ref.get("best_s"):
            # > 1: ours is faster (the reference's time over ours).
            row["speedup"] = ref["best_s"] / ours["best_s"]
            key = "peak_gpu_mib" if mode == "cuda" else "peak_rss_mib"
            if ours.get(key) and ref.get(key):
                row["memory_ratio"] = ours[key] / ref[key]  # < 1: ours needs less
        doc["timing"].append(row)

    doc["frontend"] = [load(p) for p in sorted(glob.glob(os.path.join(parts, "frontend_*.json")))]

    # The goals, as measured on a CUDA run (the released widths); a
    # --cpu run uses small configurations and checks the plumbing only.
    goals = {} if mode == "cuda" else {"note": "--cpu: small configurations, not the goals' cases"}
    speed = {r["network"]: r for r in doc["timing"] if "speedup" in r}
    if speed:
        goals["speed_at_least_1.2x"] = {n: round(r["speedup"], 3) for n, r in speed.items()}
        goals["memory_no_more"] = {n: round(r.get("memory_ratio", float("nan")), 3) for n, r in speed.items()}
    v = benches.get("vggt", {}).get("magist3r")
    if mode == "cuda" and v and v.get("best_s"):
        goals["vggt_1b_10_frames_s"] = v["best_s"]
    for f in doc["frontend"]:
        inputs = f.get("inputs", {})
        if "agents" in inputs:
            batched = "_batched" if inputs.get("batch_agents") else ""
            goals[f"frontend_{inputs['agents']}_agents{batched}_input_fps"] = inputs.get("input_frames_per_s")
    doc["goals"] = goals
    doc["passed"] = bool(doc["parity"]) and all(p.get("pass") for p in doc["parity"]) and all(
        s.get("rc") == 0 for s in doc["steps"])
    with open(out, "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")

    print(f"device check ({mode}): {'PASSED' if doc['passed'] else 'FAILED'}; {out}")
    for s in doc["steps"]:
        print(f"  step {s['step']:<28} rc {s['rc']:<3} {s['seconds']:7.1f} s")
    for p in doc["parity"]:
        print(f"  parity {p['network']:<11} {p['widths']:<5} {p['autocast']:<5} worst {p.get('worst', float('nan')):.3g} "
              f"(tolerance {p.get('tolerance', float('nan')):.3g}) {'pass' if p.get('pass') else 'FAIL'}")
    for r in doc["timing"]:
        o, ref = r.get("magist3r") or {}, r.get("reference") or {}
        print(f"  {r['network']:<11} ours {o.get('best_s', float('nan')):.4f} s, reference {ref.get('best_s', float('nan')):.4f} s,"
              f" speed-up {r.get('speedup', float('nan')):.2f}x, memory ratio {r.get('memory_ratio', float('nan')):.2f}")
    for f in doc["frontend"]:
        i = f.get("inputs", {})
        print(f"  front end {i.get('agents')} agents{' (batched)' if i.get('batch_agents') else ''}: "
              f"{i.get('input_frames_per_s', float('nan')):.1f} input frames/s")
    return 0 if doc["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
