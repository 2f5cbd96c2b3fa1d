"""A calibration upload's multipart form {name, file, contact_m?}, parsed and checked.

python-multipart is synchronous Python: a 10 MB form is seconds of the GIL, so this runs in
the twin's process (backend.twin.calibration_jobs), never the server's. A form that is not
one, or a field that is wrong, is a FormError whose text names the field.
"""

from __future__ import annotations

import io
from typing import Any

from python_multipart import parse_form

NAME_MAX = 200


class FormError(ValueError):
    """What is wrong with the form, naming the field ("file: ...")."""


def parse_multipart(content_type: str, body: bytes) -> dict[str, Any]:
    """{field name: str value, or bytes of an uploaded file}; FormError when it is not a form."""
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
        raise FormError(f"body: not a valid multipart form ({exc})") from exc
    return form


def calibration_form(form: dict[str, Any]) -> tuple[str, str, Any]:
    """(name, CSV text, contact_m) of a calibration upload, each checked (FormError naming it)."""
    upload, name = form.get("file"), form.get("name")
    if not isinstance(upload, bytes):
        raise FormError("file: a CSV upload is required")
    if not isinstance(name, str) or not name.strip():
        raise FormError("name: required")
    if len(name) > NAME_MAX or "\x00" in name:
        raise FormError(f"name: at most {NAME_MAX} characters, no NUL")
    try:
        text = upload.decode("utf-8-sig")  # a byte-order mark (Excel's CSV export) is accepted
    except UnicodeDecodeError as exc:
        raise FormError(f"file: not UTF-8 text ({exc.reason} at byte "
                                        f"{exc.start})") from exc  # fmt: skip
    contact = form.get("contact_m")
    if contact is not None and not isinstance(contact, str):
        raise FormError("contact_m: a number or comma-separated numbers")
    return name, text, contact
