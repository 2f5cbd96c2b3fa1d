"""Digestion protocols (`client.protocols`): the presets and saved ones, save (a name that
exists gets its next version), preview the reference a run of one plays; a run waiting in a
hold is continued with `run.continue_hold(operator)`."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

from antrum.client import frames
from antrum.client.calls import AsyncDriver, Call, Driver, get, one, send
from backend.api.public import ProtocolPublic
from backend.runconfig.protocol import ProtocolSteps

if TYPE_CHECKING:
    import pandas as pd


Steps = ProtocolSteps | dict[str, Any]

#: The columns of a protocol list (a preset has no id or version).
LIST_COLUMNS = ["kind", "name", "id", "version", "n_steps", "expected_s", "longest_s"]


def _steps_json(protocol: Steps) -> Any:
    if isinstance(protocol, ProtocolSteps):
        return protocol.model_dump(mode="json")
    return protocol


def preview_call(protocol: str | int | Steps, seed: int, points: int) -> Call:
    """A preset's or saved protocol's preview by name or id (GET), an unsaved one's (POST,
    which stores nothing, so it may go twice)."""
    query = {"seed": seed, "points": points}
    if isinstance(protocol, str | int):
        return get("/api/protocols/preview", {"protocol": str(protocol), **query})
    call = send("POST", "/api/protocols/preview", _steps_json(protocol))
    return replace(call, params=query, idempotent=True)


def list_frame(answer: dict[str, Any]) -> pd.DataFrame:
    """A row per preset and saved version; attrs["answer"]: every protocol with its steps."""
    pd = frames.pandas()
    rows = [{"kind": "preset", **p} for p in answer["presets"]]
    rows += [{"kind": "saved", **p} for p in answer["saved"]]
    frame = pd.DataFrame(
        [{c: r.get(c) for c in [*LIST_COLUMNS, "waits_for_operator"]} for r in rows]
    )
    frame.attrs["answer"] = answer
    return frame


class Protocols:
    def __init__(self, client: Driver) -> None:
        self.client = client

    def list(self) -> pd.DataFrame:
        return list_frame(self.client._run(one(get("/api/protocols"))))

    def save(self, protocol: Steps) -> ProtocolPublic:
        """Save (422 RequestRefused naming the step and field when no run could play it)."""
        return self.client._run(one(send("POST", "/api/protocols", _steps_json(protocol))))

    def get(self, protocol_id: int) -> ProtocolPublic:
        call = get("/api/protocols/{protocol_id}", protocol_id=protocol_id)
        return self.client._run(one(call))

    def preview(
        self, protocol: str | int | Steps, seed: int = 1, points: int = 4000
    ) -> pd.DataFrame:
        """The reference of every bellow over the whole protocol (frames.preview_frame)."""
        return frames.preview_frame(self.client._run(one(preview_call(protocol, seed, points))))

    def delete(self, protocol_id: int) -> None:
        call = send("DELETE", "/api/protocols/{protocol_id}", protocol_id=protocol_id)
        self.client._run(one(call))


class AsyncProtocols:
    def __init__(self, client: AsyncDriver) -> None:
        self.client = client

    async def list(self) -> pd.DataFrame:
        return list_frame(await self.client._run(one(get("/api/protocols"))))

    async def save(self, protocol: Steps) -> ProtocolPublic:
        return await self.client._run(one(send("POST", "/api/protocols", _steps_json(protocol))))

    async def get(self, protocol_id: int) -> ProtocolPublic:
        call = get("/api/protocols/{protocol_id}", protocol_id=protocol_id)
        return await self.client._run(one(call))

    async def preview(
        self, protocol: str | int | Steps, seed: int = 1, points: int = 4000
    ) -> pd.DataFrame:
        answer = await self.client._run(one(preview_call(protocol, seed, points)))
        return frames.preview_frame(answer)

    async def delete(self, protocol_id: int) -> None:
        call = send("DELETE", "/api/protocols/{protocol_id}", protocol_id=protocol_id)
        await self.client._run(one(call))
