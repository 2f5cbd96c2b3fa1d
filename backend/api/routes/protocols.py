"""Protocols: the presets and the saved ones (versioned), save, read, delete, and a preview of
the reference a run of one plays (controller.motion.preview)."""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Path, Query, Response
from sqlmodel import Session

from backend.api.deps import LimitsDep, SessionDep
from backend.api.public import ProtocolPublic
from backend.db.models import StoredProtocol
from backend.db.protocols import (
    delete_protocol,
    get_protocol,
    list_protocols,
    protocol_steps,
    save_protocol,
)
from backend.runconfig.model import MAX_ID
from backend.runconfig.protocol import ProtocolSteps
from backend.runconfig.resolve import check_protocol
from controller.motion.preview import PREVIEW_RATE_HZ, Preview, preview
from controller.motion.protocol import RunProtocol
from controller.motion.protocol_presets import PRESET_NAMES, preset_protocol

router = APIRouter(prefix="/protocols", tags=["protocols"])
ProtocolId = Annotated[int, Path(ge=1, le=MAX_ID, description="a saved protocol's id")]
NAMED_PATTERN = f"^({'|'.join(PRESET_NAMES)}|[0-9]{{1,15}})$"
#: The most points a preview answers (min and max per bin beyond it).
MAX_PREVIEW_POINTS = 20_000


def summary(protocol: RunProtocol, rate_hz: float) -> dict[str, Any]:
    """What a list shows of a protocol: its length (expected, and longest with every hold at
    its timeout), its step count, whether it waits for the operator."""
    return {
        "expected_s": protocol.expected_s,
        "longest_s": protocol.longest_steps(rate_hz) / rate_hz,
        "n_steps": len(protocol.steps),
        "waits_for_operator": protocol.waits_for_operator,
    }


@router.get("")
def list_all(session: SessionDep, limits: LimitsDep) -> dict[str, Any]:
    """The presets, then every saved version (by name, newest first), each with its steps."""
    rate = limits.defaults.rate_hz
    presets = []
    for name in PRESET_NAMES:
        steps = ProtocolSteps.of(preset_protocol(name))
        presets.append({**steps.model_dump(mode="json"), **summary(steps.run_protocol(), rate)})
    saved = []
    for row in list_protocols(session):
        public = ProtocolPublic.model_validate(row).model_dump(mode="json")
        saved.append({**public, **summary(protocol_steps(row).run_protocol(), rate)})
    return {"presets": presets, "saved": saved}


@router.post("", status_code=201, response_model=ProtocolPublic)
def save(body: ProtocolSteps, session: SessionDep, limits: LimitsDep) -> StoredProtocol:
    """Save a protocol; a name that exists gets its next version. Refused (422) when a run at
    the service's rate could not play it."""
    _check_playable(body, limits.defaults.rate_hz)
    return save_protocol(session, protocol=body)


@router.get("/preview")
def preview_named(
    session: SessionDep,
    protocol: Annotated[
        str, Query(pattern=NAMED_PATTERN, description="a preset's name or a saved protocol's id")
    ],
    seed: Annotated[int, Query(ge=0, le=2**31 - 1)] = 1,
    points: Annotated[int, Query(ge=10, le=MAX_PREVIEW_POINTS)] = 4000,
) -> dict[str, Any]:
    """The reference of every bellow over a preset's or a saved protocol's whole length."""
    return _preview_answer(_named(session, protocol), seed, points)


@router.post("/preview")
def preview_inline(
    body: ProtocolSteps,
    limits: LimitsDep,
    seed: Annotated[int, Query(ge=0, le=2**31 - 1)] = 1,
    points: Annotated[int, Query(ge=10, le=MAX_PREVIEW_POINTS)] = 4000,
) -> dict[str, Any]:
    """The preview of a protocol not saved (the page's editor); 422 for one a run could not
    play (its preview would be of nothing that can run)."""
    _check_playable(body, limits.defaults.rate_hz)
    return _preview_answer(body.run_protocol(), seed, points)


@router.get("/{protocol_id}", response_model=ProtocolPublic)
def read(protocol_id: ProtocolId, session: SessionDep) -> StoredProtocol:
    return _get(session, protocol_id)


@router.delete("/{protocol_id}", status_code=204)
def delete(protocol_id: ProtocolId, session: SessionDep) -> Response:
    """Delete one saved version; runs keep the steps they played."""
    if not delete_protocol(session, protocol_id=protocol_id):
        raise HTTPException(404, detail=f"protocol {protocol_id} not found")
    return Response(status_code=204)


def _get(session: Session, protocol_id: int) -> StoredProtocol:
    row = get_protocol(session, protocol_id=protocol_id)
    if row is None:
        raise HTTPException(404, detail=f"protocol {protocol_id} not found")
    return row


def _named(session: Session, name: str) -> RunProtocol:
    if name in PRESET_NAMES:
        return preset_protocol(name)
    if name.isascii() and name.isdigit() and len(name) <= 15:
        return protocol_steps(_get(session, int(name))).run_protocol()
    presets = ", ".join(PRESET_NAMES)
    raise HTTPException(422, detail=f"protocol: no preset {name[:60]!r}; presets: {presets}")


def _check_playable(body: ProtocolSteps, rate_hz: float) -> None:
    """422 for a protocol a run could not play: beyond the rate's limits or a run's length."""
    try:
        check_protocol(body, rate_hz)
    except ValueError as exc:
        # the body is the protocol: its fields are named from it ("steps.0.gains: ...")
        raise HTTPException(422, detail=str(exc).removeprefix("protocol.")) from None


def _preview_answer(protocol: RunProtocol, seed: int, points: int) -> dict[str, Any]:
    """t_s, the reference's min and max per bellow in each of at most `points` bins (mm: what
    the plot draws), the step and admittance of each bin, and the steps' spans."""
    view = preview(protocol, seed=seed)
    return {
        "name": protocol.name,
        "compressed": protocol.compressed,
        "rate_hz": PREVIEW_RATE_HZ,
        **_binned(view, points),
        "steps": [span.__dict__ for span in view.spans],
    }


def _binned(view: Preview, points: int) -> dict[str, Any]:
    n = view.t_s.size
    per_bin = max(1, math.ceil(n / points))
    bins = math.ceil(n / per_bin)
    pad = bins * per_bin - n
    ref_mm = view.ref_m * 1e3

    def fold(values: np.ndarray, fill: float) -> np.ndarray:
        padded = np.concatenate([values, np.full((pad, *values.shape[1:]), fill)])
        return padded.reshape(bins, per_bin, *values.shape[1:])

    low = np.nanmin(fold(ref_mm, np.nan), axis=1)
    high = np.nanmax(fold(ref_mm, np.nan), axis=1)
    first = np.arange(bins) * per_bin
    return {
        "t_s": view.t_s[first].tolist(),
        "ref_min_mm": np.round(low, 4).tolist(),
        "ref_max_mm": np.round(high, 4).tolist(),
        "step": view.step[first].tolist(),
        "admittance": view.admittance[first].tolist(),
    }
