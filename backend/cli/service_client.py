"""The `antrum` commands that work through the running service (replay, identify): a small
HTTP client with the service's address and token from the settings `antrum serve` reads."""

from __future__ import annotations

import argparse
import contextlib
import json
import urllib.error
import urllib.request
from typing import Any

from backend.settings import Settings


def add_service_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--url", help="the service (default: http://ANTRUM_HOST:ANTRUM_HTTP_PORT)")
    p.add_argument("--token", help="the API token (default: ANTRUM_API_TOKEN)")


class ServiceClient:
    """The few calls the command makes, with the token and a clear error for each failure."""

    def __init__(self, url: str, token: str | None) -> None:
        self.url = url.rstrip("/")
        self.headers = {"Content-Type": "application/json"}
        if token:
            self.headers["Authorization"] = f"Bearer {token}"

    def call(
        self, method: str, path: str, body: dict[str, Any] | None = None, timeout_s: float = 30
    ) -> Any:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(
            self.url + path, data=data, method=method, headers=self.headers
        )
        try:
            with urllib.request.urlopen(request, timeout=timeout_s) as response:
                text = response.read()
                return json.loads(text) if text else None
        except urllib.error.HTTPError as exc:
            detail = exc.read().decode(errors="replace")
            with contextlib.suppress(ValueError, AttributeError):  # not JSON: the text itself
                detail = json.loads(detail).get("detail", detail)
            raise ValueError(f"{method} {path}: HTTP {exc.code}: {detail}") from None
        except (urllib.error.URLError, OSError) as exc:
            raise ValueError(
                f"no Antrum service answers at {self.url} ({exc}): start it (make run or "
                "antrum serve) or pass --url"
            ) from None


def default_url(settings: Settings) -> str:
    host = f"[{settings.host}]" if ":" in settings.host else settings.host
    return f"http://{host}:{settings.http_port}"


def client_from(args: argparse.Namespace) -> ServiceClient:
    settings = Settings()
    return ServiceClient(args.url or default_url(settings), args.token or settings.api_token)
