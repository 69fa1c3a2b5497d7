"""Benchmark sweeps: config -> runs (track x planner config x seed) -> one process per run ->
results saved as each run finishes -> tables, OMPL benchmark logs + database, report.

Modules, one job each: `config` (read and check the sweep file), `spec` (the runs and their
stable keys), `worker` (one run in the current process), `isolation` (one run in a process of
its own), `executors` (local processes or Dask), `storage` (the output folder, resume),
`ompl_log` (OMPL's benchmark format and database), `report` (tables and plots), `sweep`
(the whole thing, for `gateplan bench`).
"""
