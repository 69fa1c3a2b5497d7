"""Plots, applications only: the track drawn once (`track`), a race run's figures (`race`), a
sweep's Planner Arena style figures (`sweep`)."""
