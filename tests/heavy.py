"""The tests `make test` leaves out (tests/conftest.py deselects them unless --heavy): `make test-heavy` runs them.

CI's `make test` has 25 minutes on a 2-core machine, with its venv made first. On an Intel Xeon at 2.00 GHz (the
machine of 18 December 2026, about 3x slower per solve than the AMD EPYC the suite was timed on) the whole suite
took 34 minutes. Each test here costs 17-178 s there and repeats what a cheaper test of the suite checks: the
same code path on the other store, on a second robot, on more fixed points, or in more processes. The value says what stays in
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
    "tests/workers/test_funnel_steps.py::test_the_hybrid_verifies_what_the_all_reference_verification_does":
        "95 s: the hybrid's rule, state by state (test_the_hybrid_re_simulates_a_state_whose_threshold_lies_between_"
        "the_paths and the floor's, every fast failure re-simulated): this file's other tests; all-reference c* on "
        "a trained policy: tests/workers/test_funnels.py; hybrid against reference c*: bench.pipeline, bench.funnels",
    "tests/service/api/test_schemathesis_postgres.py::test_planning_conforms_on_postgres[POST /plan]":
        "66 s: POST /plan fuzzed on SQLite (test_planning_conforms_on_sqlite); every other operation on Postgres",
    "tests/workers/test_raycluster.py::test_a_running_cluster_is_not_joined_unless_asked":
        "47 s: test_a_stale_address_file_is_not_followed, the same rule (an address only when asked) on a dead "
        "cluster's file",
    "tests/workers/test_multinode.py::test_a_job_on_two_nodes_and_one_node_killed_mid_job":
        "78 s (with its setup): make deploy-test runs a job on the compose stack's Ray head and worker; a worker "
        "killed mid-job: test_fanout's crashed worker retried by Ray",
    "tests/workers/test_runners.py::test_two_runners_two_jobs_each_run_once":
        "34 s: two runners claiming one job once, tests/service/runner/test_jobrunner.py::test_two_runners_claim_a_job_once "
        "(and the claim's compare-and-set, tests/db); a runner process handed a job: tests/service/cli/test_handoff.py",
    "tests/workers/test_runners.py::test_a_killed_runners_job_is_taken_over_after_its_heartbeat_stops":
        "57 s: the take-over after a stale heartbeat in process, tests/service/runner/test_jobrunner.py; the "
        "store's take_over, tests/db",
    "tests/service/planning/test_goal_composition.py::"
    "test_every_planner_ends_in_a_funnel_inside_the_goal_region_on_random_pairs[sst-assumed]":
        "30 s: the same for sst with verified funnels, and for the other planners with both",
    "tests/service/cli/test_security_serve.py::test_two_worker_processes_let_one_address_hold_exactly_its_cap[sqlite]":
        "27 s: test_two_worker_processes_let_exactly_the_limit_of_plans_through (the counters shared by two "
        "worker processes); the caps themselves: tests/service/api/test_limits.py",
    "tests/workers/test_funnel_steps.py::test_the_fast_paths_error_is_within_its_bound_on_funnel_states[paper-V4]":
        "17 s: the same at V <= 1 on the paper robot",
    "tests/service/cli/test_handoff.py::test_ctrl_c_cancels_a_job_a_runner_drives":
        "28 s: a runner's job cancelled through its row: tests/service/runner; Ctrl-C of a job run here: "
        "tests/workers/test_fanout.py::test_ctrl_c_cancels_and_keeps_rows",
    "tests/service/api/routes/test_jobs.py::test_a_running_job_survives_a_restart_of_the_api[sqlite]":
        "22 s: tests/service/runner/test_jobrunner_ray.py::test_shutdown_hands_a_running_job_back_and_the_next_"
        "runner_finishes_it (the same hand-back, without the API around it)",
    "tests/workers/test_fanout.py::test_hopper_jobs_cancel_stops_a_driver_in_another_process[sqlite]":
        "29 s: a cancel seen in the job's row by a driver: tests/service/api/routes/test_jobs.py's cancel test and "
        "tests/service/runner; Ctrl-C of a driver: test_ctrl_c_cancels_and_keeps_rows",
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
