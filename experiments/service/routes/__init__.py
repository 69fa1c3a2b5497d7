"""One `APIRouter` per resource: meta (health, planners, tracks), plans (validate, plan,
trajectory), jobs, and the pages (not in the schema)."""
