"""Saved protocols: save (a name that exists gets its next version), read, list, delete."""

from __future__ import annotations

from sqlalchemy import delete, func
from sqlmodel import Session, col, select

from backend.db.models import StoredProtocol
from backend.runconfig.protocol import ProtocolSteps


def save_protocol(session: Session, *, protocol: ProtocolSteps) -> StoredProtocol:
    """Store `protocol` as the next version of its name (1 for a new name)."""
    latest = session.scalar(
        select(func.max(StoredProtocol.version)).where(col(StoredProtocol.name) == protocol.name)
    )
    data = protocol.model_dump(mode="json")
    row = StoredProtocol(
        name=protocol.name,
        notes=protocol.notes,
        version=(latest or 0) + 1,
        compressed=protocol.compressed,
        steps=data["steps"],
        suspension=data["suspension"],
    )
    session.add(row)
    session.commit()
    session.refresh(row)
    return row


def get_protocol(session: Session, *, protocol_id: int) -> StoredProtocol | None:
    return session.get(StoredProtocol, protocol_id)


def list_protocols(session: Session) -> list[StoredProtocol]:
    """Every saved version, by name then newest version first."""
    query = select(StoredProtocol).order_by(
        col(StoredProtocol.name), col(StoredProtocol.version).desc()
    )
    return list(session.scalars(query))


def delete_protocol(session: Session, *, protocol_id: int) -> bool:
    """Delete one saved version (runs keep the steps they copied). False if unknown."""
    result = session.execute(delete(StoredProtocol).where(col(StoredProtocol.id) == protocol_id))
    session.commit()
    return bool(result.rowcount)  # type: ignore[attr-defined]


def protocol_steps(row: StoredProtocol) -> ProtocolSteps:
    """A saved row as the protocol it stores."""
    return ProtocolSteps.model_validate(
        {
            "name": row.name,
            "notes": row.notes,
            "compressed": row.compressed,
            "steps": row.steps,
            "suspension": row.suspension,
        }
    )
