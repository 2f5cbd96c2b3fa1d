"""Request bodies read with a size limit, and multipart forms parsed off the event loop.

A body past the limit is refused with 413 as soon as its Content-Length says so, or as soon as
that many bytes have arrived; nothing larger is ever held. The multipart parser
(python-multipart, synchronous) runs in a worker thread so a large form never stalls the loop.
"""

from __future__ import annotations

import io
from typing import Any

from fastapi import HTTPException, Request
from python_multipart import parse_form

NAME_MAX = 200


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


def parse_multipart(content_type: str, body: bytes) -> dict[str, Any]:
    """{field name: str value, or bytes of an uploaded file}; 422 when it is not a valid form."""
    form: dict[str, Any] = {}

    def on_field(field: Any) -> None:
        name = (field.field_name or b"").decode("utf-8", "replace")
        form[name] = (field.value or b"").decode("utf-8", "replace")

    def on_file(file: Any) -> None:
        name = (file.field_name or b"").decode("utf-8", "replace")
        file.file_object.seek(0)
        form[name] = file.file_object.read()

    headers = {"Content-Type": content_type.encode("latin-1"), "Content-Length": b"%d" % len(body)}
    try:
        parse_form(headers, io.BytesIO(body), on_field, on_file)
    except Exception as exc:  # python-multipart raises its own error types for a broken form
        raise HTTPException(422, detail=f"body: not a valid multipart form ({exc})") from exc
    return form


def calibration_form(form: dict[str, Any]) -> tuple[str, str, Any]:
    """(name, CSV text, contact_m) of a calibration upload, each checked (422 naming it)."""
    upload, name = form.get("file"), form.get("name")
    if not isinstance(upload, bytes):
        raise HTTPException(422, detail="file: a CSV upload is required")
    if not isinstance(name, str) or not name.strip():
        raise HTTPException(422, detail="name: required")
    if len(name) > NAME_MAX or "\x00" in name:
        raise HTTPException(422, detail=f"name: at most {NAME_MAX} characters, no NUL")
    try:
        text = upload.decode("utf-8-sig")  # a byte-order mark (Excel's CSV export) is accepted
    except UnicodeDecodeError as exc:
        raise HTTPException(422, detail=f"file: not UTF-8 text ({exc.reason} at byte "
                                        f"{exc.start})") from exc  # fmt: skip
    contact = form.get("contact_m")
    if contact is not None and not isinstance(contact, str):
        raise HTTPException(422, detail="contact_m: a number or comma-separated numbers")
    return name, text, contact
