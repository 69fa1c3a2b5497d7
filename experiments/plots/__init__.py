"""Plots: the track drawn once (`track`), a race run's figures (`race`); applications only."""
