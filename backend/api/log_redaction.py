"""No token reaches the server's log: a `token=` query value in any line of uvicorn's access
and connection loggers is written as `token=[redacted]`.

A browser's WebSocket cannot send an Authorization header, so the page (and a script) may open
the stream as `/api/stream?token=…`; uvicorn logs that URL at INFO ('"WebSocket /api/stream?…"
[accepted]' on "uvicorn.error", a GET's request line on "uvicorn.access"). The filter rewrites the
record's arguments, so every handler, file or console, sees the redacted line.
"""

from __future__ import annotations

import logging
import re

#: uvicorn's loggers that print request lines (access) and WebSocket handshakes (error).
LOGGERS = ("uvicorn.access", "uvicorn.error")
_TOKEN = re.compile(r"(?i)((?:^|[?&;])(?:access_)?token=)[^&\s\"']*")
REDACTED = r"\1[redacted]"


def redact(text: str) -> str:
    """`text` with every token query value replaced."""
    return _TOKEN.sub(REDACTED, text)


class RedactTokens(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) if isinstance(a, str) else a for a in record.args)
        if isinstance(record.msg, str):
            record.msg = redact(record.msg)
        return True


def redact_tokens() -> RedactTokens:
    """Install the filter on uvicorn's loggers; returns it, for `unredact`."""
    redaction = RedactTokens()
    for name in LOGGERS:
        logging.getLogger(name).addFilter(redaction)
    return redaction


def unredact(redaction: RedactTokens) -> None:
    for name in LOGGERS:
        logging.getLogger(name).removeFilter(redaction)
