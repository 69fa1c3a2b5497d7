"""`gateplan serve`: the planning service (HTTP API, jobs, browser page) over the library.

Layers, each with one job (the reference: README.md beside this file):

    app        create_app: one router per resource, the token as a security dependency
    routes/    meta (health, planners, tracks), plans (validate, plan, trajectory), jobs, pages
    auth       where the token comes from, what a usable one is, the dependency that checks it
    errors     the one error shape, the statuses each route documents, the body limit
    state      the options, the plan and racing-line worker pools, the job store
    models     request bodies composed from the settings layer (nothing restated)
    ops        one transport-free function per operation, run in the workers
    pool       worker processes: isolation, liveness, timeouts
    jobs       the job store: index, lanes, queue, limits; jobrun runs one job
    submit     a job request become the job's input folder
    summary    a job's results and summary per track x planner; report: a race's report.html
"""
