"""The application layer: every user-facing flow, written once, typed in and typed out.

One module per topic: jobs (submit, resume, cancel, delete, inspect; running them is service/runner/'s),
plans, validation, scenarios, executions,
inspection (fixed points, samples, policies, counts), model (simulate, limit cycles, predict),
database (migrate, check). The CLI, the REST API and the pages only parse, call one of these
and render; a rule, a limit or a default is decided here, so every front door gets it.
"""
