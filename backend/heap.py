"""Long-lived objects kept out of the garbage collector's full passes.

A full (generation 2) collection walks every object the process tracks; the server imports
numpy, scipy, pyarrow, SQLAlchemy, pydantic, Dask and Optuna, about 180,000 of them, and one
pass held the GIL 80 to 90 ms, measured, while a request built a list of 1000 runs. On the
event loop's thread that is an e-stop answered 90 ms late. `gc.freeze()` moves every object
that exists now to the permanent generation, which no collection walks (the same pass after
it: 8 ms). Frozen objects are still freed by their reference counts; only a cycle among them
is never collected, so this is called once the long-lived ones (modules, the app, the engine)
exist, and again after a large lazy import (numba, on the first export). The worker process
calls it too, once its imports are done: a full pass there (10 to 15 ms) would be a missed
step, though its loop keeps so few objects that none came in 60,000 steps measured.
"""

from __future__ import annotations

import gc


def freeze_long_lived(*, collect_first: bool) -> None:
    """Every object tracked now moves out of the reach of later collections (gc.freeze).
    collect_first: a full collection first, so that start-up's garbage cycles (Alembic's
    migration context, say) are freed rather than frozen; not while serving, where that
    collection is the very stall this avoids (what requests hold then stays, a one-time cost)."""
    if collect_first:
        gc.collect()
    gc.freeze()
