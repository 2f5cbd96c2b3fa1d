"""The access log without the page's polling: uvicorn's line for a successful read of the API
or of the page's assets is dropped, every other line is kept.

One open page polls the status every second and the alarms every five (web/js), and a study's
page its progress every second: 927 lines in 12 minutes, burying what the log is read for.
Kept: every request that changes something (POST, PUT, PATCH, DELETE), every answer that is
not 2xx (refusals, errors, 304s and redirects among them), downloads (a run's or a study's
.csv and .parquet) and each load of the page; its scripts and styles are left out too.
Installed on uvicorn's "uvicorn.access" logger by the app's lifespan, after uvicorn has
configured its logging.
"""

from __future__ import annotations

import logging

ACCESS_LOGGER = "uvicorn.access"
READS = ("GET", "HEAD")
DOWNLOADS = (".csv", ".parquet")


#: The page itself: its load is logged (once per open), its 30-odd scripts and styles are not.
PAGE = ("/", "/index.html")


def is_routine_read(method: str, path: str, status: int) -> bool:
    """A successful read of the API's JSON (what a polling page asks over and over) or of one
    of the page's scripts, styles and images (about 32 lines per page load)."""
    route = path.partition("?")[0]
    return (
        method in READS
        and 200 <= status < 300
        and route not in PAGE
        and not route.endswith(DOWNLOADS)
    )


class QuietPolling(logging.Filter):
    """Drops uvicorn's access record of a routine read (is_routine_read). uvicorn logs
    '%s - "%s %s HTTP/%s" %d' with (client, method, path and query, HTTP version, status);
    a record of any other shape is kept."""

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        if not isinstance(args, tuple) or len(args) != 5:
            return True
        _client, method, path, _version, status = args
        if not (isinstance(method, str) and isinstance(path, str) and isinstance(status, int)):
            return True
        return not is_routine_read(method, path, status)


def quiet_polling() -> QuietPolling:
    """Install the filter on uvicorn's access logger; returns it, for `loud_again`."""
    quiet = QuietPolling()
    logging.getLogger(ACCESS_LOGGER).addFilter(quiet)
    return quiet


def loud_again(quiet: QuietPolling) -> None:
    """Remove what quiet_polling installed (an app shut down, another may start in-process)."""
    logging.getLogger(ACCESS_LOGGER).removeFilter(quiet)
