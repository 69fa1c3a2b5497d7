"""Speed and experiment scripts (applications, not tests): each prints its figures as ratios
against a baseline measured in the same process. Run them as `python -m experiments.perf.NAME`."""
