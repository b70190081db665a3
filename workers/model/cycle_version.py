"""The version of find_limit_cycle's method, in a module of its own: a request's check reads the cycles stored with
it without loading the reference step and numba (workers.model.limit_cycle re-exports it)."""

#: The method find_limit_cycle's theta* comes from, stored with each cycle (fixed_points.cycle_version): a job
#: reads a stored cycle instead of recomputing it only when this matches. Change it with anything that moves
#: theta* by a bit (the reference step, the scan, Brent's tolerances): older rows are then recomputed.
LIMIT_CYCLE_VERSION = "reference-brentq-1e-15/1"
