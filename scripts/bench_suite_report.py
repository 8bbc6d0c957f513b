#!/usr/bin/env python3
"""Tables and a spread plot from the benchmark suite's results.jsonl.

    python3 scripts/bench_suite_report.py RESULTS.jsonl OUT.md OUT.svg "MACHINE NOTE"

Every run counts: a failed run, or one that left agents out of the world
frame, lowers the coverage; the joint ATE is over the agents in the world
frame only (so it is always read next to the coverage)."""
import json
import math
import sys
from collections import OrderedDict

TYPES = OrderedDict([("replica", "replica-like, 2 agents"), ("aria", "aria-like, 3 agents"),
                     ("apartment4", "4-room apartment, 4 agents"), ("office8", "office, 8 agents")])
CONFIGS = OrderedDict([("points", "points + PGO"), ("joint", "joint + PGO"), ("ricp", "ricp + PGO"),
                       ("nopgo", "points, no PGO"), ("final_ricp", "each alone, then RICP"),
                       ("single", "single agent (own alignment each)")])


def stats(values):
    v = [x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))]
    if not v:
        return None, None, 0
    m = sum(v) / len(v)
    sd = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0
    return m, sd, len(v)


def fmt(values, scale=1.0, digits=2, pct=False):
    m, sd, n = stats([None if x is None else x * scale for x in values])
    if m is None:
        return "n/a"
    s = ("%.*f ± %.*f" % (digits, m, digits, sd))
    return s + (" %" if pct else "")


def main():
    rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
    out_md, out_svg, note = sys.argv[2], sys.argv[3], sys.argv[4] if len(sys.argv) > 4 else ""
    md = ["# Benchmark suite (%s)" % note, "",
          "%d runs. Mean ± standard deviation over scenes and source seeds. Joint ATE: one Sim(3) for "
          "the agents in the world frame; coverage: share of all agents' window frames placed in the "
          "world frame (a failed run counts 0). Single agent: every agent alone, each with its own "
          "alignment (its coverage counts the first agent only)." % len(rows), ""]
    md.append("| scene | configuration | runs | joint ATE (cm) | coverage | agents in world | "
              "per-agent ATE, own alignment (cm) | accuracy (cm) | completeness (cm) | F-score @2cm | "
              "frames/s | inter-agent loop P / R | failed |")
    md.append("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for t, tname in TYPES.items():
        for c, cname in CONFIGS.items():
            sel = [r for r in rows if r["type"] == t and r["config"] == c]
            if not sel:
                continue
            failed = sum(1 for r in sel if r.get("error") or r.get("rc", 0) != 0)
            aiw = ["%d/%d" % (r.get("agents_in_world", 0), r.get("agents", 0)) for r in sel if "agents" in r]
            own = []
            for r in sel:
                if c == "single":
                    own += (r.get("per_agent_ate_cm") or []) + (r.get("parts_ate_cm") or [])
            lp = fmt([r.get("loop_precision") for r in sel], 100, 0)
            lr = fmt([r.get("loop_recall") for r in sel], 100, 0)
            md.append("| %s | %s | %d | %s | %s | %s | %s | %s | %s | %s | %s | %s | %d |" % (
                tname, cname, len(sel), fmt([r.get("joint_ate_cm") for r in sel]),
                fmt([r.get("coverage") for r in sel], 100, 1, True),
                ", ".join(sorted(set(aiw))) or "-", fmt(own) if own else "-",
                fmt([r.get("accuracy_cm") for r in sel]), fmt([r.get("completeness_cm") for r in sel]),
                fmt([r.get("fscore") for r in sel], 100, 1, True), fmt([r.get("fps") for r in sel], 1, 1),
                "%s / %s" % (lp, lr) if lp != "n/a" else "-", failed))
    # Linking against what the ground truth allows, and loop recall by pair
    # of agents (pairs with a true loop between them).
    md += ["", "Coverage relative to the linkable bound (agents joined to agent_0 through co-visible "
           "ground-truth frames), and inter-agent loop recall by pair of agents: of the agent pairs with "
           "a true loop, the share with at least one found, and the mean recall over those pairs.", "",
           "| scene | configuration | coverage / bound | agent pairs with a loop found | mean pair recall |",
           "| --- | --- | ---: | ---: | ---: |"]
    for t, tname in TYPES.items():
        for c, cname in CONFIGS.items():
            sel = [r for r in rows if r["type"] == t and r["config"] == c]
            if not sel or c == "single":
                continue
            rel = [r["coverage"] / r["linkable_bound"] for r in sel if r.get("linkable_bound")]
            pairs = [p for r in sel for p in (r.get("loop_pairs") or [])]
            found = sum(1 for p in pairs if p[1] > 0)
            md.append("| %s | %s | %s | %s | %s |" % (
                tname, cname, fmt(rel, 100, 1, True) if rel else "-",
                "%d/%d" % (found, len(pairs)) if pairs else "-",
                fmt([p[1] / p[0] for p in pairs], 100, 0, True) if pairs else "-"))
    open(out_md, "w").write("\n".join(md) + "\n")

    # Spread plot: joint ATE of every run (log scale), a column per
    # configuration, a panel per scene type; hollow markers for runs whose
    # coverage is below 100 %.
    configs = [c for c in CONFIGS if any(r["config"] == c for r in rows)]
    types = [t for t in TYPES if any(r["type"] == t for r in rows)]
    pw, ph, left, top = 70 * max(1, len(configs)), 260, 60, 40
    width = left + len(types) * (pw + 30) + 20
    height = top + ph + 120
    vals = [r["joint_ate_cm"] for r in rows if r.get("joint_ate_cm")]
    lo = math.log10(max(0.1, min(vals))) if vals else -1
    hi = math.log10(max(vals)) if vals else 2
    lo, hi = math.floor(lo), math.ceil(hi + 1e-9)
    if hi <= lo:
        hi = lo + 1
    svg = ['<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif" '
           'font-size="11">' % (width, height),
           '<text x="%d" y="18" font-size="14">Joint ATE of every run (cm, log scale); hollow: coverage '
           '&lt; 100 %%</text>' % left]
    y = lambda v: top + ph - (math.log10(v) - lo) / (hi - lo) * ph
    for k in range(lo, hi + 1):
        yy = top + ph - (k - lo) / (hi - lo) * ph
        svg.append('<line x1="%d" x2="%d" y1="%.1f" y2="%.1f" stroke="#ddd"/>' % (left, width - 20, yy, yy))
        svg.append('<text x="%d" y="%.1f" text-anchor="end">%g</text>' % (left - 4, yy + 4, 10 ** k))
    colors = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"]
    for ti, t in enumerate(types):
        x0 = left + ti * (pw + 30)
        svg.append('<text x="%d" y="%d" font-weight="bold">%s</text>' % (x0 + 5, top - 6, TYPES[t]))
        svg.append('<rect x="%d" y="%d" width="%d" height="%d" fill="none" stroke="#999"/>' % (x0, top, pw, ph))
        for ci, c in enumerate(configs):
            cx = x0 + 35 + ci * 70
            svg.append('<text transform="translate(%d,%d) rotate(40)">%s</text>' % (cx - 10, top + ph + 12,
                                                                                  CONFIGS[c]))
            sel = [r for r in rows if r["type"] == t and r["config"] == c]
            for i, r in enumerate(sel):
                v = r.get("joint_ate_cm")
                if not v:
                    svg.append('<text x="%d" y="%d" fill="%s">x</text>' % (cx - 3, top + ph - 4, colors[ci % 6]))
                    continue
                full = (r.get("coverage") or 0) >= 0.999
                svg.append('<circle cx="%.1f" cy="%.1f" r="3.5" stroke="%s" fill="%s"/>' % (
                    cx - 12 + 24 * (i + 0.5) / max(1, len(sel)), y(max(v, 10 ** lo)), colors[ci % 6],
                    colors[ci % 6] if full else "none"))
    svg.append("</svg>")
    open(out_svg, "w").write("\n".join(svg) + "\n")


if __name__ == "__main__":
    main()
