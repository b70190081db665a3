"""bench/terrain.py's output: the success table (the targets marked), the plans' table, the failures, time per
decision, energy per metre and wall time per method, and the figure (success against difficulty)."""

from __future__ import annotations

import statistics

import numpy as np

from bench._common import machine, markdown_table
from bench.terrain_plans import NO_PLAN, PLAN_METHODS

FAMILIES = {
    "stairs": ("stairs", "step_height", (0.05, 0.1, 0.15, 0.2), {"direction": "updown", "tread": 0.5}),
    "stones": ("stones", "gap", (0.1, 0.2, 0.3, 0.5), {"stone": 0.6}),
    "rough": ("rough", "sigma", (0.02, 0.05, 0.1), {"segment": 0.25}),
}
#: The issue's targets, for foothold-aware control: (family, level, push sigma) -> the least success rate.
TARGETS = {("stairs", 0.1, 0.0): 0.99, ("stairs", 0.1, 0.2): 0.95, ("stones", 0.3, 0.0): 0.95, ("rough", 0.05, 0.0): 0.99}
#: The methods the targets are for (marked in the table where a target row is).
FOOTHOLD_AWARE = ("online-foothold", "plan-foothold")


def _share(rows) -> float | None:
    return sum(r["success"] for r in rows) / len(rows) if rows else None


def _cell(rows, method: str, target: float | None) -> str:
    share = _share(rows)
    if share is None:
        return "-"
    out = f"{100 * share:.1f} % of {len(rows)}"
    no_plan = sum(r["failure"] == NO_PLAN for r in rows)
    if no_plan:
        out += f" ({no_plan} {NO_PLAN})"
    if target is not None and method in FOOTHOLD_AWARE:
        out += " (met)" if share >= target else " (not met)"
    return out


def _grouped(results: dict) -> dict:
    by: dict = {}
    for r in results.values():
        f, lv, s, m, _ = r["key"]
        by.setdefault((f, float(lv), float(s), m), []).append(r)
    return by


def _p(xs, q: float) -> str:
    return f"{np.percentile(xs, q):.2f}" if xs else "-"


def _counts(items) -> str:
    out: dict = {}
    for k in items:
        out[k] = out.get(k, 0) + 1
    return ", ".join(f"{k} {v}" for k, v in sorted(out.items())) or "-"


def plans_table(plans: dict, families, courses: int) -> str:
    """Per family and level: the plans found and the planner's time and tree (median; max over all)."""
    rows = []
    for f in families:
        _, option, levels, _ = FAMILIES[f]
        for lv in levels:
            mine = [p for k, p in plans.items() if k[0] == f and k[1] == lv and k[2] < courses]
            if not mine:
                continue
            ms, nodes = [p["ms"] for p in mine], [p["nodes"] for p in mine]
            steps = [p["n_steps"] for p in mine if p["found"]]
            rows.append([f, f"{option} {lv:g}", f"{sum(p['found'] for p in mine)} of {len(mine)}",
                         f"{statistics.median(ms) / 1000:.1f}", f"{max(ms) / 1000:.1f}",
                         f"{statistics.median(nodes):.0f}", max(nodes),
                         f"{statistics.median(steps):.0f}" if steps else "-"])
    return markdown_table(["family", "level", "plans found", "planning s p50", "max", "nodes p50", "max",
                           "steps p50"], rows)


def report(results: dict, plans: dict, families, sigmas, methods, courses: int, cfg: dict) -> str:
    out = [f"machine: {machine()}\n",
           (f"## up to {courses} courses per family and level (a cell says its trials), 20 m each; start {tuple(cfg['start'])}, goal gait "
           f"{tuple(cfg['goal'])} beyond X = {cfg['goal_x']:g} m; stairs {cfg.get('stairs_direction', 'updown')}; "
           f"{cfg['plant']} plant; NMPC budget {cfg['nmpc_budget_ms']:.2f} ms a decision; plans: "
           f"{cfg.get('planner', '-')}, at most {cfg.get('plan_nodes', '-')} nodes\n")]
    by = _grouped(results)
    rows = []
    for f in families:
        _, option, levels, _ = FAMILIES[f]
        for lv in levels:
            for s in sigmas:
                target = TARGETS.get((f, lv, s))
                cells = [f, f"{option} {lv:g}", f"{s:g}"]
                cells += [_cell(by.get((f, lv, s, m), []), m, target) for m in methods]
                cells.append(f">= {100 * target:.0f} %" if target else "")
                rows.append(cells)
    out.append("### Success (the goal gait beyond the goal position)\n")
    out.append(markdown_table(["family", "level", "push sigma", *methods, "target (foothold-aware)"], rows))
    out.append(f"\nA plan method's course without a plan within the budget counts as a failure ({NO_PLAN}, "
               f"counted in its cell); (met) and (not met) mark the foothold-aware methods against the targets.\n")
    if plans and any(m in PLAN_METHODS for m in methods):
        out.append("### Plans on the terrain (one a course, shared by the plan methods)\n")
        out.append(plans_table(plans, families, courses) + "\n")
    out.append("### Failures, time per apex decision, energy per metre, wall time per trial\n")
    rows = []
    for m in methods:
        mine = [r for r in results.values() if r["key"][3] == m]
        if not mine:
            continue
        ms = [x for r in mine for x in r["ms"]]
        epm = [r["energy"] / r["distance"] for r in mine if r["success"] and r["distance"] > 0]
        wall = [r["wall_s"] for r in mine if r.get("wall_s") is not None and r["failure"] != NO_PLAN]
        rows.append([m, len(mine), _counts(r["failure"] for r in mine if r["failure"]),
                     f"{statistics.median(ms):.2f}" if ms else "-", _p(ms, 99),
                     f"{statistics.median(epm):.0f}" if epm else "-",
                     f"{statistics.median(wall):.2f}" if wall else "-",
                     _counts(md for r in mine for md in r["modes"])])
    out.append(markdown_table(["method", "trials", "failures", "decision ms p50", "p99", "J/m (median, successes)",
                               "trial wall s (median)", "how it chose (steps)"], rows))
    return "\n".join(out)


def figure(path: str, results: dict, families, sigmas, methods) -> None:
    """Success against difficulty, a panel per family (columns) and push sigma (rows), one line per method; the
    targets as black stars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = _grouped(results)
    fig, axes = plt.subplots(len(sigmas), len(families), figsize=(4.2 * len(families), 3.4 * len(sigmas)),
                             squeeze=False)
    for row, s in zip(axes, sigmas):
        for ax, f in zip(row, families):
            _, option, levels, _ = FAMILIES[f]
            for i, (m, marker) in enumerate(zip(methods, "osD^vP")):
                ys = [_share(by.get((f, lv, s, m), [])) for lv in levels]
                # thinner and smaller in turn: a line under another at the same share still shows
                ax.plot(levels, [np.nan if y is None else 100 * y for y in ys], marker=marker, color=f"C{i}", label=m,
                        lw=2.8 - 0.4 * i, ms=9.0 - 1.2 * i)
            for (tf, tl, ts), share in TARGETS.items():
                if tf == f and ts == s:
                    ax.plot([tl], [100 * share], marker="*", ms=12, color="k", ls="none", label="target")
            ax.set_title(f"{f}, push sigma {s:g}")
            ax.set_xlabel(f"{option} (m)")
            ax.set_ylim(-2, 102)
            ax.grid(alpha=0.3)
        row[0].set_ylabel("success (%)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    for ax in axes.flat:  # the target's handle, from whichever panel has one
        h, lab = ax.get_legend_handles_labels()
        if "target" in lab and "target" not in labels:
            handles.append(h[lab.index("target")])
            labels.append("target")
    ncol = min(len(labels), 2 * len(families))
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8)
    fig.tight_layout(rect=(0, 0.3 * -(-len(labels) // ncol) / fig.get_figheight(), 1, 1))
    fig.savefig(path, dpi=120)
