"""How bench/optimal.py's rows are read: the best cost found by a time, and the anytime figure of each planner's
cost against planning time."""

from __future__ import annotations

import statistics


def cost_at(history, t_ms: float, objective: str):
    """The best plan's cost in `objective` found by t_ms (None before the first): history rows are
    (elapsed ms, cost, energy, steps)."""
    best = None
    for elapsed, cost, energy, n in history:
        if elapsed <= t_ms:
            best = energy if objective == "energy" else n
    return best


def anytime_figure(path: str, by, labels, budget_ms: float, scenarios) -> None:
    """Cost against time per planner (energy), as OMPL's Planner Arena draws it: the median over the paper's
    scenarios' plans (`scenarios`) of the best energy found by each time, normalised by rrt-goal's on the same
    scenario. by: (label, scenario) -> bench/optimal.py's rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    times = np.geomspace(10, budget_ms, 60)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for label in labels:
        if "steps" in label:
            continue
        curves = []
        for sc in scenarios:
            ref = statistics.median([r["energy"] for r in by[("rrt-goal", sc)] if r["found"]])
            for r in by[(label, sc)]:
                hist = r["history"] or ([(r["elapsed_ms"], r["energy"], r["energy"], r["steps"])] if r["found"] else [])
                curves.append([next((e for t_, _, e, _ in reversed(hist) if t_ <= t), np.nan) / ref for t in times])
        arr = np.array(curves, dtype=float)
        with np.errstate(all="ignore"):
            ax.plot(times, np.nanmedian(arr, axis=0), label=label)
    ax.set_xscale("log")
    ax.set_xlabel("planning time (ms)")
    ax.set_ylabel("plan energy / rrt-goal's median (median over plans)")
    ax.axhline(0.8, color="0.6", ls=":", lw=0.8)
    ax.legend(fontsize=7)
    ax.set_title("anytime: the best plan's energy against planning time, the paper's four scenarios", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
