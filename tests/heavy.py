"""The tests `make test` leaves out (tests/conftest.py deselects them unless --heavy): `make test-heavy` runs them.

CI's `make test` has 25 minutes on a 2-core machine, with its venv made first. On an Intel Xeon at 2.00 GHz (the
machine of 18 December 2026, about 3x slower per solve than the AMD EPYC the suite was timed on) the whole suite
took 34 minutes. Each test here costs a minute or more there and repeats what a cheaper test of the suite checks:
the same code path on the other store, on a second robot, or on more fixed points. The value says what stays in
`make test` for it. A test is listed here by its node id exactly; tests/test_heavy.py checks each one exists.
"""

HEAVY: dict[str, str] = {
    "tests/workers/test_funnel_steps.py::"
    "test_the_hybrid_gives_the_all_reference_c_star_on_every_fixed_point_of_the_paper_table":
        "178 s: test_the_hybrid_verifies_what_the_all_reference_verification_does, the same comparison on 3 fixed "
        "points (c* inside the level, and c* = 0); bench.pipeline compares c* on all 40 of the dense table",
    "tests/test_compose_stack.py::test_the_compose_services_as_local_processes_make_a_job_a_policy_and_a_plan":
        "122 s: tests/test_compose.py checks the file (schema, commands, tokens, variables); make deploy-test runs "
        "the stack in Docker; the runner and the API's token are each tested on their own",
    "tests/service/cli/test_handoff.py::test_a_job_handed_to_a_runner_gives_the_rows_of_a_job_run_here[postgres]":
        "98 s: the same test on SQLite; a runner on Postgres: tests/workers/test_runners.py",
    "tests/workers/test_trajopt_solvers.py::test_the_neighbour_solver_loses_no_row_of_the_dense_table":
        "66 s: test_the_neighbour_solver_loses_no_row_of_the_paper_table; bench.solver compares both solvers on "
        "the dense table and a whole-box sample, row by row",
    "tests/service/api/routes/test_jobs.py::test_optimise_then_train_over_rest[postgres]":
        "30 s: the same over SQLite; jobs and policies on Postgres: tests/db and test_cancel_stops_a_running_job...",
    "tests/service/api/routes/test_jobs.py::test_a_running_job_survives_a_restart_of_the_api[postgres]":
        "27 s: the same on SQLite; a job taken over on Postgres: tests/workers/test_runners.py",
    "tests/workers/test_fanout.py::test_killed_driver_loses_only_what_was_in_flight[sqlite]":
        "35 s: the same on Postgres",
    "tests/workers/test_fanout.py::test_hopper_jobs_cancel_stops_a_driver_in_another_process[postgres]":
        "37 s: the same on SQLite; a cancel on Postgres: test_cancel_stops_a_running_job_keeps_its_rows... [postgres]",
    "tests/service/cli/test_security_serve.py::"
    "test_two_worker_processes_let_one_address_hold_exactly_its_cap[postgres]":
        "29 s: the same on SQLite; the limits' counters on Postgres: test_two_worker_processes_let_exactly_the_"
        "limit_of_plans_through[postgres]",
    "tests/workers/model/test_reference_table.py::test_every_row_of_the_paper_table[reference-1e-06-big]":
        "26 s: the same on the paper robot; the scaled robot against it: tests/workers/model/test_similarity.py",
    "tests/workers/test_funnel_steps.py::test_the_fast_paths_error_is_within_its_bound_on_funnel_states[small]":
        "24 s: the same on the paper robot",
}

#: Where a test taking db_url (SQLite and Postgres: tests/conftest.py) runs on both stores in make test: the store
#: itself (tests/db), the workers (jobs' rows, faults), the runners (claims and take-overs are compare-and-sets),
#: and the limits, holds and resources the API keeps in the store (shared across worker processes). Elsewhere under
#: tests/service (routes, use cases, the CLI, planning) the Postgres variant is heavy: that code reaches the store
#: through db.store only, whose every query tests/db runs on both.
BOTH_STORES = ("tests/db/", "tests/workers/", "tests/service/runner/", "tests/service/api/test_limits.py",
               "tests/service/api/test_security_", "tests/service/api/test_resources.py",
               "tests/service/cli/test_security_serve.py")


def is_heavy(item) -> bool:
    """Listed in HEAVY, or the Postgres variant (db_url's) of a test outside BOTH_STORES."""
    if item.nodeid in HEAVY:
        return True
    params = getattr(getattr(item, "callspec", None), "params", {})
    return params.get("db_url") == "postgres" and not item.nodeid.startswith(BOTH_STORES)
