"""The client's types are the routes' own: every operation of the app's OpenAPI document has
its entry in antrum.client.routes (a JSON answer's model, a file, or nothing), each entry is
the route's `response_model` itself where the route declares one, and the schema the client
validates with is the schema the document gives. A field added to a response model without
the client, or a route whose answer changes shape, fails here."""

from __future__ import annotations

import copy
from typing import Any

import pytest
from fastapi.routing import APIRoute
from pydantic import TypeAdapter, create_model

from antrum.client.routes import EMPTY, FILES, RESPONSES
from backend.api.main import create_app
from backend.api.openapi import exact_integers
from backend.api.public import RunPublic, RunsPublic
from backend.settings import Settings


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Any:
    url = f"sqlite:///{tmp_path_factory.mktemp('drift') / 'antrum.db'}"
    return create_app(Settings(database_url=url, viser_port=0))  # no lifespan: never started


@pytest.fixture(scope="module")
def document(app: Any) -> dict[str, Any]:
    return dict(app.openapi())


def operations(document: dict[str, Any]) -> list[tuple[str, str, str, dict[str, Any]]]:
    """(METHOD, path, 2xx status, its response) of every operation."""
    found = []
    for path, item in document["paths"].items():
        for method, operation in item.items():
            for status, response in operation["responses"].items():
                if status.startswith("2"):
                    found.append((method.upper(), path, status, response))
    return found


def api_routes(routes: list[Any]) -> list[APIRoute]:
    """Every APIRoute of the app, in the routers it includes too."""
    found: list[APIRoute] = []
    for route in routes:
        if isinstance(route, APIRoute):
            found.append(route)
        elif hasattr(route, "original_router"):  # an included router
            found.extend(api_routes(route.original_router.routes))
    return found


def route_of(routes: list[APIRoute], method: str, path: str, operation_id: str) -> APIRoute:
    """The route of a document's operation: its method, the end of its path (the routers'
    prefixes come before it) and its name (the start of its operationId)."""
    (route,) = [
        r
        for r in routes
        if method in r.methods and path.endswith(r.path) and operation_id.startswith(r.name)
    ]
    return route


def inline(node: Any, defs: dict[str, Any]) -> Any:
    """`node` with every $ref replaced by what it names, and without titles (named after the
    route's function, not the shape) or defaults (FastAPI leaves an answer's out: a default
    is for input)."""
    if isinstance(node, list):
        return [inline(item, defs) for item in node]
    if not isinstance(node, dict):
        return node
    if "$ref" in node:
        return inline(defs[node["$ref"].rsplit("/", 1)[1]], defs)
    dropped = ("title", "$defs", "default")
    return {k: inline(v, defs) for k, v in node.items() if k not in dropped}


def client_schema(kind: Any) -> Any:
    schema = TypeAdapter(kind).json_schema(mode="serialization")
    exact_integers(schema)  # as the document writes integer bounds (backend.api.openapi)
    return inline(schema, copy.deepcopy(schema.get("$defs", {})))


def test_every_operation_is_known_to_the_client(document: dict[str, Any]) -> None:
    known = {key[:2] for key in RESPONSES} | FILES | EMPTY
    served = {(method, path) for method, path, _, _ in operations(document)}
    assert served - known == set(), "operations the client has no type for"
    assert known - served == set(), "client entries for operations the app does not serve"
    for method, path, status, _ in operations(document):
        if (method, path) in EMPTY:
            assert status == "204"
        elif (method, path) not in FILES:
            assert (method, path, int(status)) in RESPONSES, (method, path, status)


def test_the_client_types_are_the_routes_response_models(
    app: Any, document: dict[str, Any]
) -> None:
    routes = api_routes(app.routes)
    checked = 0
    for path, item in document["paths"].items():
        for method, operation in item.items():
            route = route_of(routes, method.upper(), path, operation["operationId"])
            key = (method.upper(), path, route.status_code or 200)
            if route.response_model is not None and key in RESPONSES:
                client, server = RESPONSES[key], route.response_model
                assert client is server or client == server, f"{key}: {server} != {client}"
                checked += 1
    assert checked > 30


def test_the_client_schemas_are_the_documents(document: dict[str, Any]) -> None:
    defs = document["components"]["schemas"]
    compared = 0
    for method, path, status, response in operations(document):
        content = response.get("content", {}).get("application/json")
        if content is None or (method, path) in FILES:
            continue
        kind = RESPONSES[(method, path, int(status))]
        assert client_schema(kind) == inline(content["schema"], defs), (method, path, status)
        compared += 1
    assert compared > 40
    # and the comparison tells shapes apart: a run is not a page of runs, nor a field short
    run = document["paths"]["/api/runs/{run_id}"]["get"]["responses"]["200"]["content"]
    assert client_schema(RunsPublic) != inline(run["application/json"]["schema"], defs)
    fewer = create_model("RunShort", __base__=RunPublic, source_run_id=(int, ...))
    assert client_schema(fewer) != inline(run["application/json"]["schema"], defs)
