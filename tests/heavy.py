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
    "tests/workers/test_trajopt_solvers.py::test_the_neighbour_solver_loses_no_row_of_the_dense_table":
        "66 s: test_the_neighbour_solver_loses_no_row_of_the_paper_table; bench.solver compares both solvers on "
        "the dense table and a whole-box sample, row by row",
    "tests/workers/model/test_reference_table.py::test_every_row_of_the_paper_table[reference-1e-06-big]":
        "26 s: the same on the paper robot; the scaled robot against it: tests/workers/model/test_similarity.py",
    "tests/workers/test_funnel_steps.py::test_the_fast_paths_error_is_within_its_bound_on_funnel_states[small]":
        "24 s: the same on the paper robot",
    "tests/service/cli/test_train_handoff.py::test_the_funnels_job_of_a_training_goes_where_the_command_says":
        "112 s: the rule it follows (a live runner's beat, else here) is run_chained's, which "
        "tests/service/cli/test_handoff.py tests for hopper optimise with a real runner; the chained funnels job "
        "itself: tests/service/api/routes/test_funnels_jobs.py",
    "tests/workers/test_runners.py::test_a_runner_runs_an_execution_job_with_progress":
        "77 s: tests/service/runner/test_execution_job.py runs execution jobs through the same driver, with "
        "progress; a real runner process: the other tests of tests/workers/test_runners.py",
}

#: Where a test taking db_url (SQLite and Postgres: tests/conftest.py) runs on both stores in make test: the store
#: itself (tests/db: every query, the claims and take-overs that are compare-and-sets) and the limits and holds the
#: API keeps in the store (shared across worker processes). Elsewhere (the workers, the runners, routes, use cases,
#: the CLI) the Postgres variant is heavy: that code reaches the store through db.store only. Postgres stays in make
#: test beyond tests/db where it is the point: the Postgres-only tests (pg_store, pg_database: two runners and a
#: killed runner's take-over, a Postgres restart mid-job, the pool's fallback) and schemathesis on Postgres.
BOTH_STORES = ("tests/db/", "tests/service/api/test_limits.py", "tests/service/api/test_security_")


def is_heavy(item) -> bool:
    """Listed in HEAVY, or the Postgres variant (db_url's) of a test outside BOTH_STORES."""
    if item.nodeid in HEAVY:
        return True
    params = getattr(getattr(item, "callspec", None), "params", {})
    return params.get("db_url") == "postgres" and not item.nodeid.startswith(BOTH_STORES)
