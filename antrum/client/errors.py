"""What the client raises, one exception per kind of answer, each with the server's words.

A refused request (422) carries the server's `[{loc, msg}]` and reads as the sentence the
page shows ("duration_s: Input should be greater than 0"); not found (404), a conflict (409:
a run already live, a run that is not), a wrong or missing token (401) and the server's own
failures (5xx) are each their own class, all under AntrumError. The service not answering at
all is ServiceUnreachable, a ConnectionError."""

from __future__ import annotations

from typing import Any

#: The parts of a loc the page leaves out: where the field is, not which (web/js/api.js).
_WHERE = ("body", "query", "path")


class AntrumError(Exception):
    """Every error of antrum.client: `status` (None: no answer), `method`, `path`, `detail`."""

    def __init__(
        self,
        message: str,
        *,
        status: int | None = None,
        method: str = "",
        path: str = "",
        detail: Any = None,
    ) -> None:
        super().__init__(message)
        self.status = status
        self.method = method
        self.path = path
        self.detail = detail


class RequestRefused(AntrumError, ValueError):
    """422: the server refused a value. `errors` is its list of {loc, msg, type}; str() is
    the sentence the page shows, "field: what is wrong; other.field: ..."."""

    @property
    def errors(self) -> list[dict[str, Any]]:
        return list(self.detail) if isinstance(self.detail, list) else []


class NotFound(AntrumError, LookupError):
    """404: no such run, study, profile, protocol or job (or route)."""


class Conflict(AntrumError, RuntimeError):
    """409: the state refuses it (a run not live, a study running, metrics before the end)."""


class RunAlreadyLive(Conflict):
    """409 on starting a run: another run is live. Stop it (or wait for it) and start again."""


class AuthFailed(AntrumError, PermissionError):
    """401 or 403: the token is missing or wrong, or the request's origin is refused. Pass
    token=... or set ANTRUM_API_TOKEN to the service's."""


class ServerError(AntrumError, RuntimeError):
    """5xx: the service failed or could not take the request now (503: worker or database)."""


class ServiceUnreachable(AntrumError, ConnectionError):
    """No answer: the service is not running at that address, or the connection dropped."""


class VersionMismatch(UserWarning):
    """The server's API version is not this client's (warned once per client)."""


def refusal_sentence(detail: Any) -> str:
    """A 422 detail as the page words it (web/js/api.js errorText, without the status):
    "loc.without.where: msg" per item, joined by "; "; a plain string as it is."""
    if isinstance(detail, str):
        return detail
    if not isinstance(detail, list):
        return str(detail)
    parts = []
    for item in detail:
        if not isinstance(item, dict):
            parts.append(str(item))
            continue
        loc = ".".join(str(p) for p in item.get("loc", []) if p not in _WHERE)
        msg = str(item.get("msg", item))
        parts.append(f"{loc}: {msg}" if loc else msg)
    return "; ".join(parts)


def error_for(status: int, body: Any, method: str, path: str) -> AntrumError:
    """The exception for an HTTP error answer (`body` its JSON, or text)."""
    detail = body.get("detail", body) if isinstance(body, dict) else body
    words = refusal_sentence(detail) if status == 422 else str(detail or "").strip()
    where = {"status": status, "method": method, "path": path, "detail": detail}
    if status == 422:
        return RequestRefused(words, **where)
    said = f"{method} {path}: {words}" if words else f"{method} {path}: HTTP {status}"
    if status == 404:
        return NotFound(said, **where)
    if status == 409:
        live = (method == "POST" and path in ("/api/runs",)) or path.endswith("/replay")
        return (RunAlreadyLive if live else Conflict)(said, **where)
    if status in (401, 403):
        hint = " (pass token=... or set ANTRUM_API_TOKEN)" if status == 401 else ""
        return AuthFailed(said + hint, **where)
    if status >= 500:
        return ServerError(said, **where)
    return AntrumError(said, **where)


class JobFailed(AntrumError, RuntimeError):
    """A job of the service's twin (an identification) ended failed; the message says why."""
