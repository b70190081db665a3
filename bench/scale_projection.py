"""What a table of 10^6 solves would take on N nodes of this machine's kind (bench/scale.py's last section): the
solvers' time from the measured per-solve cost, the one driver's from its measured per-row cost, the larger of the
two. Only the driver writes rows today (workers/fanout.py): it is the part that does not grow with N."""

from __future__ import annotations

from bench._common import markdown_table


def marginal_driver_ms(runs: list[dict], largest: dict) -> float:
    """The driver's CPU per row beyond its fixed start-up (imports, Ray's start, the limit cycles): the slope
    between the smallest and the largest run, or the largest run's average when there is one run only."""
    cpu = lambda r: r["driver_cpu_ms_per_row"] * r["rows"]  # noqa: E731 - ms
    small = min((r for r in runs if "driver_cpu_ms_per_row" in r), key=lambda r: r["rows"], default=largest)
    if small["rows"] >= largest["rows"] or "driver_cpu_ms_per_row" not in largest:
        return largest.get("driver_cpu_ms_per_row", 0.0)
    return (cpu(largest) - cpu(small)) / (largest["rows"] - small["rows"])


def projection(per_solve_ms: float, driver_row_ms: float, *, cpus: int = 2, rows: int = 1_000_000,
               nodes=(1, 2, 4, 8, 16, 32, 64)) -> list[str]:
    """A `rows`-solve table on N nodes of `cpus` CPUs each: the solvers take rows x per-solve / (N x cpus), the one
    driver rows x its per-row cost; the job takes the larger (the fixed start-up of some 10 s aside)."""
    saturates = per_solve_ms / (cpus * driver_row_ms)
    table = [[n, f"{rows * per_solve_ms / (n * cpus) / 60e3:.1f}", f"{rows * driver_row_ms / 60e3:.1f}",
              f"{max(rows * per_solve_ms / (n * cpus), rows * driver_row_ms) / 60e3:.1f}",
              "driver" if n > saturates else "solvers"] for n in nodes]
    return [f"## A {rows:,}-solve table on N nodes of this kind ({cpus} CPUs each), one driver", "",
            f"from the measured per-solve cost {per_solve_ms:.2f} ms (wall x CPUs per row of the largest run) and "
            f"the driver's per-row cost {driver_row_ms:.3f} ms (its own CPU per row beyond its start-up, the slope "
            f"between the smallest and the largest run, plus the time its write waits on the database per row, "
            f"measured by the insert-rate run): time = max(solves x "
            f"per-solve / (N x CPUs), rows x driver per-row). The driver saturates at N = {saturates:.1f} nodes "
            f"({1000 / driver_row_ms:,.0f} rows/s).", "",
            markdown_table(["nodes", "solvers min", "driver min", "job min", "bottleneck"], table)]
