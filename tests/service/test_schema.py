"""The schema tells the truth: Schemathesis generates requests for every operation of
`/openapi.json` (valid and invalid, fixed seed, at most 25 per operation) against a real server,
and every answer must be no 5xx crash, a documented status code and a documented content type.

The server has small caps (budgets, timeout, queue), so a generated valid request is cheap; its
504s and 429s are documented answers, not failures.
"""

from __future__ import annotations

import collections
import time

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    status_code_conformance,
)

from tests.service.conftest import TOKEN, Server

CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance]
SEEN: collections.Counter = collections.Counter()  # status codes answered, over every case
FAILED: list[str] = []


@pytest.fixture(scope="module")
def hostile_target(tmp_path_factory):
    s = Server(
        tmp_path_factory.mktemp("schema"),
        plan_timeout=2,
        max_iterations=300,
        max_time_limit=0.2,
        max_queued=1,
    ).start()
    yield s
    s.stop()


@pytest.fixture(scope="module", autouse=True)
def summary_line(request):
    """Schemathesis' summary in pytest's output: cases, operations, status codes, seconds."""
    t0 = time.monotonic()
    yield
    if SEEN:
        codes = ", ".join(f"{c}: {n}" for c, n in sorted(SEEN.items()))
        line = (
            f"schemathesis: {sum(SEEN.values())} cases, every operation, {len(FAILED)} failures "
            f"(not_a_server_error, status_code_conformance, content_type_conformance) in "
            f"{time.monotonic() - t0:.0f} s; statuses {codes}"
        )
        reporter = request.config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write_line(line)


@pytest.fixture(scope="module")
def api_schema(hostile_target):
    schema = schemathesis.openapi.from_url(
        hostile_target.url + "/openapi.json", headers={"Authorization": f"Bearer {TOKEN}"}
    )
    # explicit examples and generated cases only: Hypothesis' max_examples bounds each operation
    schema.config.phases.update(phases=["examples", "fuzzing"])
    return schema


schema = schemathesis.pytest.from_fixture("api_schema")


def test_every_operation_is_in_the_schema_with_its_security(api_schema):
    spec = api_schema.raw_schema
    operations = [(p, m) for p, ms in spec["paths"].items() for m in ms]
    assert len(operations) == 14, operations
    assert spec["components"]["securitySchemes"]["bearer"]["scheme"] == "bearer"
    for path, methods in spec["paths"].items():
        for method, op in methods.items():
            assert op.get("security") == [{"bearer": []}], (method, path)
            assert "401" in op["responses"], (method, path)
    events = spec["paths"]["/api/jobs/{job_id}/events"]["get"]["responses"]["200"]
    assert list(events["content"]) == ["text/event-stream"]


@schema.parametrize()
@settings(
    max_examples=25,
    derandomize=True,  # a fixed seed: the same cases on every run
    deadline=None,
    database=None,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=list(HealthCheck),
)
def test_schemathesis(case, hostile_target):
    response = case.call(
        base_url=hostile_target.url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30
    )
    SEEN[response.status_code] += 1
    try:
        case.validate_response(
            response, checks=CHECKS, headers={"Authorization": f"Bearer {TOKEN}"}
        )
    except Exception:
        FAILED.append(f"{case.method} {case.path} -> {response.status_code}")
        raise
