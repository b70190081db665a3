"""Our results beside the paper authors' (shared/reference): which jobs are the paper's, and
the optimisation table compared row by row."""

from __future__ import annotations

import numpy as np

from workers.reference_data import PAPER_ALPHA, PAPER_FIXED_POINTS, PAPER_GRID, load_table
from workers.model.lyapunov import evenly_spaced_levels
from workers.sampler import GridSampler


def is_paper_grid(spec) -> bool:
    """True when an optimisation job (an OptimiseJobSpec) covers the paper's grid: its 7 fixed
    points, 5 x 21 initial conditions each (the level values linspace(0, 1, 5), however the job gave them), alpha
    0.9; only then does a row-by-row comparison mean anything."""
    n_levels, angles = PAPER_GRID
    return (isinstance(spec.sampler, GridSampler) and spec.sampler.same_grid(evenly_spaced_levels(n_levels, 1.0), angles)
            and set(map(tuple, spec.fixed_points)) >= set(PAPER_FIXED_POINTS)
            and abs(spec.settings["lyapunov"]["alpha"] - PAPER_ALPHA) < 1e-12)


def paper_rows_by_key() -> dict[tuple[float, float, int], dict]:
    """(fixed_xdot, fixed_y, ic_index) -> the paper's row; ic_index is level-major as in our grid."""
    t = load_table("paper_table.csv")
    out = {}
    for i in range(len(t["xdot"])):
        fp = (float(t["fixed_xdot"][i]), float(t["fixed_y"][i]))
        levels, angles = PAPER_GRID
        ic = int(round(t["level"][i] * (levels - 1))) * angles + int(t["angle_index"][i])
        out[(fp[0], fp[1], ic)] = {k: float(v[i]) for k, v in t.items()}
    return out


def compare_with_paper(rows) -> dict:
    """rows: our samples on the paper grid (db.records.ExportRow, or anything with the same attributes).

    Returns the figures of the main job: the feasible share off the fixed point, ours and the paper's;
    the share of rows both solved where our MCOT <= the paper's * 1.005; the median and largest ratio."""
    paper = paper_rows_by_key()
    matched = [(r, paper.get((float(r.fixed_xdot), float(r.fixed_y), int(r.ic_index)))) for r in rows]
    matched = [(r, p) for r, p in matched if p is not None]
    off = [(r, p) for r, p in matched if p["level"] > 0]
    both = [(r, p) for r, p in matched if r.feasible and p["snopt_exitflag"] == 1]
    ratio = np.array([r.step_mcot / p["mcot"] for r, p in both]) if both else np.array([np.nan])
    per_fp = {}
    for fp in PAPER_FIXED_POINTS:
        ours = [r for r, p in matched if (float(r.fixed_xdot), float(r.fixed_y)) == fp]
        theirs = [p for (xd, y, _), p in paper.items() if (xd, y) == fp]
        per_fp[fp] = {
            "paper_feasible": float(np.mean([p["snopt_exitflag"] == 1 for p in theirs])),
            "paper_mean_mcot": float(np.mean([p["mcot"] for p in theirs if p["snopt_exitflag"] == 1])),
            "ours_feasible": float(np.mean([r.feasible for r in ours])) if ours else float("nan"),
        }
    return {
        "n_matched": len(matched),
        "off_fixed_point": len(off),
        "feasible_off_fixed_point": float(np.mean([r.feasible for r, _ in off])) if off else float("nan"),
        "paper_feasible_off_fixed_point": float(np.mean([p["snopt_exitflag"] == 1 for _, p in off])) if off else float("nan"),
        "both_solved": len(both),
        "mcot_within_0p5pct": float(np.mean(ratio <= 1.005)) if both else float("nan"),
        "mcot_ratio_median": float(np.median(ratio)),
        "mcot_ratio_max": float(np.max(ratio)),
        "per_fixed_point": per_fp,
    }


def compare_limit_cycles(params=None) -> list[dict]:
    """The paper's 7 limit cycles: our theta* (found with the reference path) beside theirs."""
    from workers.model import DEFAULT_PARAMS, find_limit_cycle

    ref = load_table("paper_limit_cycles.csv")
    out = []
    for xd, yy, paper_theta in zip(ref["fixed_xdot"], ref["fixed_y"], ref["theta_star"]):
        lc = find_limit_cycle(float(xd), float(yy), params or DEFAULT_PARAMS)
        out.append({"xdot": lc.xdot, "y": lc.y, "theta_star": lc.theta, "paper_theta_star": float(paper_theta),
                    "difference": lc.theta - float(paper_theta), "mcot": lc.mcot, "one_step_error": lc.error})
    return out


def paper_policy_fig5_bins() -> dict[tuple[float, float], list[float]]:
    """The paper's own policy on (7, 1.3), binned as Fig. 5, from their simulated next states."""
    from workers.model import OrbitalLyapunov
    from workers.validate import fig5_bins

    t = load_table("paper_policy_test_7_1.3.csv")
    fp = (7.0, 1.3)
    v = OrbitalLyapunov().value(np.c_[t["next_xdot"], t["next_y"]], fp)
    return {fp: fig5_bins(v)}
