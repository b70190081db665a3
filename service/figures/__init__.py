"""Figures and animations for a person (presentation): drawn from plans and executions, never computing them."""
