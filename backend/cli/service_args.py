"""The `antrum` commands that work through the running service (replay, identify, twin, study
--service) reach it with antrum.client, at the address and with the token the settings
`antrum serve` reads give (ANTRUM_HOST, ANTRUM_HTTP_PORT, ANTRUM_API_TOKEN), unless --url /
--token say otherwise."""

from __future__ import annotations

import argparse

from antrum.client import Client
from backend.settings import Settings


def add_service_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--url", help="the service (default: http://ANTRUM_HOST:ANTRUM_HTTP_PORT)")
    p.add_argument("--token", help="the API token (default: ANTRUM_API_TOKEN)")


def default_url(settings: Settings) -> str:
    host = f"[{settings.host}]" if ":" in settings.host else settings.host
    return f"http://{host}:{settings.http_port}"


def client_from(args: argparse.Namespace) -> Client:
    """A client of the service the arguments (or the settings) name."""
    settings = Settings()
    return Client(args.url or default_url(settings), args.token or settings.api_token)
