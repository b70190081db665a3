"""The result store (db.store.Store). db imports neither workers nor service."""

#: The robot every row stored before migration 0012 belongs to, and the default of every create: the paper's hopper.
PAPER_ROBOT_ID = 1
