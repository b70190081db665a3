"""The job runner: the process side of jobs, beside the front doors (api/, cli/).

- drivers.py: the one registry from job kind to driver (every driver is a workers.jobs.JobDriver: one
  skeleton), run_stored_job (a job of any kind, to its end), its Ray task body and run_job (the CLI's way);
- chaining.py: what follows a job of a kind (a training's funnels job), the runner's rules;
- execute.py: the execute job's driver (it rolls plans out: the planning layer, which workers/ cannot import);
- trial_fanout.py: an execution's trials in chunks over Ray tasks;
- jobrunner.py: JobRunner, the thread of a long-lived process (the API's, `hopper runner`) that claims
  jobs from the store and runs each in a Ray task.

The use cases record jobs and never import this package (tests/test_architecture.py).
"""
