"""`gateplan serve`: the planning service (HTTP API, jobs, browser page) over the library.

Layers: `ops` (one transport-free function per operation, the same library calls the CLI
makes), `pool` (worker processes that run them), `jobs` (sweeps on disk), `app` (FastAPI).
"""
