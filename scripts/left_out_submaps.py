#!/usr/bin/env python3
"""Why submaps stayed out of the world frame, over finished `magist3r run` folders.

    python3 scripts/left_out_submaps.py RUN_DIR [RUN_DIR ...]
    python3 scripts/left_out_submaps.py WORK/runs/*_points      # a bench_suite.sh work folder

Reads each run's run.json only. Every component other than the world's (the
component of agent_0's first submap) is classed by what the loops between it
and the world's component did, the strongest outcome winning:
  refused      a link was proposed and the free-space check refused it;
  pcm          loops were verified, but no consistent pair formed (PCM);
  no_verified  no loop between them passed verification.
Prints one line per such component, then the submaps of each class summed
over the runs (docs/benchmarks.md, "Links checked where their whole clique puts
them"), then the intra-agent merges that failed, by reason and, for the
inlier-share failures, by share (from the agents' warnings)."""
import collections
import json
import os
import re
import sys


def components(server):
    # keyframe_positions: per agent, per submap [x, y, z, component]
    return {(agent, i): p[3] for agent, rows in server["keyframe_positions"].items() for i, p in enumerate(rows)}


def classify(server):
    comp = components(server)
    world = comp[("agent_0", 0)]
    outcomes = collections.defaultdict(collections.Counter)
    for loop in server["loops"]:
        a, b = comp[tuple(loop["query"])], comp[tuple(loop["candidate"])]
        if (a == world) == (b == world):
            continue
        other = a if b == world else b
        if not loop["verified"]:
            outcomes[other]["failed"] += 1
        elif "refused" in loop["failure"]:
            outcomes[other]["refused"] += 1
        elif "PCM" in loop["failure"]:
            outcomes[other]["pcm"] += 1
        else:
            outcomes[other]["other"] += 1
    for c in sorted(set(comp.values()) - {world}):
        submaps = [k for k, v in comp.items() if v == c]
        o = outcomes[c]
        cls = "refused" if o["refused"] else ("pcm" if o["pcm"] else "no_verified")
        yield c, submaps, dict(o), cls


def main(runs):
    if not runs:
        sys.exit(__doc__)
    total = collections.Counter()
    merges = collections.Counter()
    shares = collections.Counter()
    submaps_seen = 0
    for run in runs:
        path = os.path.join(run, "run.json")
        try:
            r = json.load(open(path))
            server = r["server"]
        except (OSError, ValueError, KeyError) as e:
            sys.exit(f"left_out_submaps.py: {path}: not a finished run's run.json ({e})")
        submaps_seen += sum(len(v) for v in server["keyframe_positions"].values())
        for c, submaps, o, cls in classify(server):
            total[cls] += len(submaps)
            agents = sorted({a for a, _ in submaps})
            print(f"{os.path.basename(os.path.normpath(run))}: component {c}, {len(submaps)} submaps of "
                  f"{', '.join(agents)}; loops into the world's: {o} -> {cls}")
        for agent in r.get("agents", {}).values():
            for w in agent.get("warnings", []):
                if not w.startswith("merge of window"):
                    continue
                m = re.search(r"failed \((too few inliers|residual too large)", w)
                merges[m.group(1) if m else "other"] += 1
                m = re.search(r"\((\d+) of (\d+) correspondences\)", w)
                if m:
                    share = int(m.group(1)) / int(m.group(2))
                    shares["20-30 %" if share >= 0.2 else "under 20 %"] += 1
    left = sum(total.values())
    print(f"\n{len(runs)} runs, {submaps_seen} submaps, {left} left out of the world: "
          f"refused {total['refused']}, verified loops without a consistent pair {total['pcm']}, "
          f"no verified loop {total['no_verified']}")
    print(f"failed intra-agent merges: {sum(merges.values())} ({dict(merges)}); "
          f"inlier share of those that failed on it: {dict(shares)}")


if __name__ == "__main__":
    main(sys.argv[1:])
