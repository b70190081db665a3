"""The dense table's pipeline as a user types it, today's settings beside the new defaults (issue 33):

    hopper optimise <bench.optimise.DENSE_ARGS>    the table (40 fixed points x 105)
    hopper train                                   the policy, then its verified funnels (the chained funnels job)
    hopper scenarios                               the paper's four scenarios planned (rrt, rrt-goal, seeds 0-9)

    .venv/bin/python -m bench.pipeline [--side both|old|new] [--keep DIR [--saved]] [--publish]
                                       [--old-train-args "..."] [--new-train-args "..."]

Each stage is one process on a fresh SQLite file, timed from its start to its exit; the load (os.getloadavg)
is read before each. "old" is today's pipeline: `hopper optimise --solver legacy` (every solve cold) and `hopper
train --funnel-method reference` (solve_ivp on every funnel state); "new" the defaults. The training has no
"today's" switch of its own here: --old-train-args passes one when the training's own switch exists (for
example the 12,000-row sample), and both sides otherwise train as `hopper train` does by default. The bench
only calls the commands, so it measures whatever they do when it runs.

Figures compared (new against old): MCOT on every row both solve (largest new - old, target <= 1e-6), the
feasible share (not lower), c* per fixed point (not lower), the Fig. 5 shares per validation point, the
scenarios' found / verified / median steps. Target: the new pipeline <= 120 s end to end on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench._common import machine, markdown_table, publish
from bench.optimise import DENSE_ARGS

REPO = Path(__file__).resolve().parents[1]
HOPPER = str(Path(sys.executable).parent / "hopper")
#: The flags that select today's behaviour, stage by stage (none for the scenarios: their planner is unchanged).
OLD_FLAGS = {"optimise": ["--solver", "legacy"], "train": ["--funnel-method", "reference"], "scenarios": []}
TARGET_S = 120.0
MCOT_ATOL = 1e-6


def run_stage(args: list[str], url: str) -> dict:
    """One hopper command to its exit: its wall time, the 1-minute load before it, its JSON output."""
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run([HOPPER, *args, "--db", url, "--json"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"hopper {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return {"wall": wall, "load": load, "out": json.loads(proc.stdout)}


def run_side(side: str, folder: Path, train_args: list[str], saved: bool = False) -> dict:
    """The three commands of one side on a fresh database, then its figures read back from the store; with
    `saved`, a side this bench ran before into `folder` (its stage times in SIDE.json) is read back instead."""
    db, record = folder / f"{side}.db", folder / f"{side}.json"
    url = f"sqlite:///{db}"
    if saved and record.exists() and db.exists():
        stages = json.loads(record.read_text())
        return {"side": side, "url": url, "stages": stages, **figures(url, stages)}
    db.unlink(missing_ok=True)
    old = side == "old"
    stages = {}
    print(f"{side}: optimise ...", file=sys.stderr, flush=True)
    stages["optimise"] = run_stage(["optimise", *DENSE_ARGS, *(OLD_FLAGS["optimise"] if old else [])], url)
    print(f"{side}: train + funnels ...", file=sys.stderr, flush=True)
    stages["train"] = run_stage(["train", "--checkpoint-dir", str(folder / f"{side}-checkpoints"), *train_args,
                                 *(OLD_FLAGS["train"] if old else [])], url)
    print(f"{side}: scenarios ...", file=sys.stderr, flush=True)
    stages["scenarios"] = run_stage(["scenarios", *(OLD_FLAGS["scenarios"] if old else [])], url)
    record.write_text(json.dumps(stages))
    return {"side": side, "url": url, "stages": stages, **figures(url, stages)}


def figures(url: str, stages: dict) -> dict:
    from db.store import Store

    store = Store(url)
    try:
        job_id = stages["optimise"]["out"]["job_id"]
        rows = {(r.fixed_xdot, r.fixed_y, r.ic_index): (r.feasible, r.step_mcot, r.level)
                for r in store.samples.export(job_id=job_id)}
        train = stages["train"]["out"]
        funnels_job = store.jobs.get(train["funnels_job_id"]) if train.get("funnels_job_id") else None
        funnels = {(f.fixed_xdot, f.fixed_y): f for f in store.funnels.list(train["policy_id"], controller="policy")}
        return {"rows": rows, "train_seconds": train["train_seconds"], "n_train_rows": train["n_rows"],
                "validation": train["validation"], "funnels": funnels,
                "funnels_seconds": (funnels_job.result or {}).get("elapsed") if funnels_job else None,
                "funnels_method": next(iter(funnels.values())).method if funnels else None,
                "scenarios": stages["scenarios"]["out"]["scenarios"]}
    finally:
        store.close()


def feasible_share(rows: dict) -> float:
    off = [v for v in rows.values() if (v[2] or 0) > 0]
    return sum(bool(v[0]) for v in off) / len(off)


def stage_table(runs: dict) -> str:
    header = ["stage", *[f"{s} s (load before)" for s in runs]]
    out = []
    for stage, label in (("optimise", "hopper optimise (the table)"), ("train", "hopper train (policy + funnels)"),
                         ("scenarios", "hopper scenarios")):
        out.append([label, *[f"{r['stages'][stage]['wall']:.1f} ({r['stages'][stage]['load']:.1f})"
                             for r in runs.values()]])
    out.append(["  of which training (train_seconds)", *[f"{r['train_seconds']:.1f}" for r in runs.values()]])
    out.append(["  of which funnels (the funnels job's elapsed)",
                *[f"{r['funnels_seconds']:.1f} ({r['funnels_method']} path)" if r["funnels_seconds"] is not None
                  else "-" for r in runs.values()]])
    out.append(["**end to end**", *[f"**{sum(s['wall'] for s in r['stages'].values()):.1f}**"
                                    for r in runs.values()]])
    return markdown_table(header, out)


def compare(old: dict, new: dict) -> list[str]:
    """The new side's figures against the old's, with a verdict on each target."""
    both = [k for k in old["rows"] if k in new["rows"] and old["rows"][k][0] and new["rows"][k][0]]
    worse = max((new["rows"][k][1] - old["rows"][k][1] for k in both), default=0.0)
    lost = sum(1 for k in old["rows"] if old["rows"][k][0] and not new["rows"].get(k, (False,))[0])
    fs_old, fs_new = feasible_share(old["rows"]), feasible_share(new["rows"])
    points = sorted(set(old["funnels"]) | set(new["funnels"]))
    c_rows, c_lower = [], 0
    for p in points:
        a, b = old["funnels"].get(p), new["funnels"].get(p)
        ca, cb = (a.c_star if a else float("nan")), (b.c_star if b else float("nan"))
        c_lower += not (cb >= ca)
        c_rows.append((f"({p[0]:.3g}, {p[1]:.3g})", f"{ca:.3f}", f"{cb:.3f}", f"{cb - ca:+.3f}"))
    ok = lambda flag: "yes" if flag else "**NO**"  # noqa: E731
    lines = ["## Figures, new against old", "",
             markdown_table(("figure", "old", "new", "target met"), [
                 ("rows solved feasible (off the fixed point)", f"{100 * fs_old:.2f} %", f"{100 * fs_new:.2f} %",
                  ok(fs_new >= fs_old)),
                 ("rows feasible in old, not in new", "", f"{lost}", ok(lost == 0)),
                 (f"largest MCOT new - old over {len(both):,} rows both solve", "", f"{worse:.2e}",
                  ok(worse <= MCOT_ATOL)),
                 ("fixed points whose c* is lower in new", "", f"{c_lower} of {len(points)}", ok(c_lower == 0)),
                 ("rows the policy was trained on", f"{old['n_train_rows']:,}", f"{new['n_train_rows']:,}", ""),
             ]), "", "### Fig. 5: V(x_k+1) after one step with the policy, per validation point", "",
             markdown_table(("fixed point", "below 0.1: old", "new", "below 0.3: old", "new", "decreased: old", "new"),
                            [(f"({a['fixed_point'][0]:g}, {a['fixed_point'][1]:g})",
                              *[f"{100 * r[k]:.1f} %" for k in ("below_0_1", "below_0_3", "decreased")
                                for r in (a, b)])
                             for a, b in zip(old["validation"], new["validation"])]), "",
             "### The paper's four scenarios (`hopper scenarios`: seeds 0-9, N_p = 1000)", "",
             markdown_table(("planner", "start -> goal", "found old / new", "verified old / new",
                             "median steps old / new", "paper's steps"),
                            [(a["planner"], f"({a['start'][0]:g}, {a['start'][1]:g}) -> ({a['goal'][0]:g}, "
                              f"{a['goal'][1]:g})", f"{a['found']}/{a['n']} / {b['found']}/{b['n']}",
                              f"{a['verified']} / {b['verified']}", f"{a['median_steps']} / {b['median_steps']}",
                              a["paper_steps"]) for a, b in zip(old["scenarios"], new["scenarios"])]), "",
             "### c* per fixed point (the policy's funnels, 2,000 states each)", "",
             markdown_table(("fixed point", "c* old", "c* new", "new - old"), c_rows)]
    return lines


def side_summary(run: dict) -> list[str]:
    fs = feasible_share(run["rows"])
    cs = [f.c_star for f in run["funnels"].values()]
    sc = run["scenarios"]
    return [f"- {run['side']}: {len(run['rows']):,} rows, {100 * fs:.2f} % feasible off the fixed point; policy on "
            f"{run['n_train_rows']:,} rows; c* on {sum(c > 0 for c in cs)} of {len(cs)} fixed points (min "
            f"{min(cs, default=0):.3f}); scenarios found {sum(r['found'] for r in sc)} of {sum(r['n'] for r in sc)}, "
            f"verified {sum(r['verified'] or 0 for r in sc)}"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--side", choices=("both", "old", "new"), default="both")
    ap.add_argument("--keep", type=Path, help="keep the databases and checkpoints in this folder")
    ap.add_argument("--old-train-args", default="", help="extra `hopper train` flags of today's side")
    ap.add_argument("--new-train-args", default="", help="extra `hopper train` flags of the new side")
    ap.add_argument("--saved", action="store_true", help="read back a side already run into --keep's folder "
                    "(SIDE.db and SIDE.json) instead of running it again")
    ap.add_argument("--publish", action="store_true", help="write docs/results/pipeline.md")
    args = ap.parse_args()

    folder = args.keep or Path(tempfile.mkdtemp(prefix="hopper-bench-pipeline-"))
    folder.mkdir(parents=True, exist_ok=True)
    sides = ["old", "new"] if args.side == "both" else [args.side]
    extra = {"old": shlex.split(args.old_train_args), "new": shlex.split(args.new_train_args)}
    runs = {s: run_side(s, folder, extra[s], saved=args.saved) for s in sides}

    said = {"old": " ".join(["optimise", *OLD_FLAGS["optimise"], "; train", *OLD_FLAGS["train"],
                             *extra["old"]]), "new": " ".join(["the defaults", *extra["new"]])}
    lines = [f"machine: {machine()}; load (1-minute average) before each stage in brackets", "",
             f"`hopper optimise {' '.join(DENSE_ARGS)}`, `hopper train`, `hopper scenarios` on a fresh SQLite file "
             "per side; " + "; ".join(f"{s}: {said[s]}" for s in sides), "",
             "## Stage times (process start to exit)", "", stage_table(runs), ""]
    if "new" in runs:
        total = sum(s["wall"] for s in runs["new"]["stages"].values())
        lines.append(f"new pipeline end to end: {total:.1f} s (target <= {TARGET_S:.0f} s: "
                     f"{'met' if total <= TARGET_S else 'not met'})")
    lines += [""] + [line for r in runs.values() for line in side_summary(r)] + [""]
    if len(runs) == 2:
        lines += compare(runs["old"], runs["new"])
    text = "\n".join(lines) + "\n"
    if args.publish:
        publish(text, str(REPO / "docs" / "results" / "pipeline.md"), "Pipeline")
    else:
        print(text)
    if args.keep:
        print(f"databases kept in {folder}", file=sys.stderr)


if __name__ == "__main__":
    main()
