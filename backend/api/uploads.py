"""Request bodies read with a size limit: a body past the limit is refused with 413 as soon as
its Content-Length says so, or as soon as that many bytes have arrived; nothing larger is ever
held. (What an upload holds is parsed in the twin's process: backend.twin.calibration_form.)
"""

from __future__ import annotations

from fastapi import HTTPException, Request


def _too_large(limit: int) -> HTTPException:
    return HTTPException(
        413, detail=f"the request body is larger than {limit} bytes (ANTRUM_UPLOAD_MAX_BYTES)"
    )


async def read_capped(request: Request, limit: int) -> bytes:
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise _too_large(limit)
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise _too_large(limit)
        chunks.append(chunk)
    return b"".join(chunks)
