"""No id is ever given twice: not by the schema (migration 0007 keeps every row and id of a
database made before it), not by the service after a delete, and no cache answers for an id
whose row is gone."""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import TYPE_CHECKING

from alembic import command

from backend.db.migrate import alembic_config, upgrade_head

if TYPE_CHECKING:
    from harness import Service

NOW = "2026-12-25 00:00:00"


def _insert(conn: sqlite3.Connection, table: str, **given: object) -> int:
    """A row with every NOT NULL column filled (a value of its type), `given` overriding."""
    fill = {"INTEGER": 0, "FLOAT": 0.0, "BOOLEAN": 0, "DATETIME": NOW, "BLOB": b"\0"}
    values: dict[str, object] = {}
    for _cid, name, kind, notnull, _default, pk in conn.execute(f"PRAGMA table_info({table})"):
        if notnull and not pk:
            values[name] = fill.get(kind.split("(")[0], "x")
    values |= given
    names = ", ".join(values)
    marks = ", ".join("?" for _ in values)
    cur = conn.execute(f"INSERT INTO {table} ({names}) VALUES ({marks})", tuple(values.values()))
    return int(cur.lastrowid or 0)


def _insert_run(conn: sqlite3.Connection) -> int:
    return _insert(conn, "run")


def test_migration_keeps_rows_and_then_never_reuses_an_id(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path}/old.db"
    command.upgrade(alembic_config(url), "0006_studies")
    with sqlite3.connect(tmp_path / "old.db") as conn:
        ids = [_insert_run(conn) for _ in range(3)]
        _insert(conn, "sample_block", run_id=ids[2], start_step=0)
        _insert(conn, "event", run_id=ids[2])
    upgrade_head(url)
    with sqlite3.connect(tmp_path / "old.db") as conn:
        conn.execute("PRAGMA foreign_keys=ON")
        assert [r[0] for r in conn.execute("SELECT id FROM run ORDER BY id")] == ids
        # the copy into AUTOINCREMENT form cascaded nothing
        assert conn.execute("SELECT COUNT(*) FROM sample_block").fetchone()[0] == 1
        assert conn.execute("SELECT COUNT(*) FROM event").fetchone()[0] == 1
        conn.execute("DELETE FROM run WHERE id = ?", (ids[2],))
        assert _insert_run(conn) == ids[2] + 1
        sql = "SELECT sql FROM sqlite_master WHERE name = ?"
        for table in ("run", "event", "calibration", "rig_profile", "study", "alarm_ack"):
            assert "AUTOINCREMENT" in conn.execute(sql, (table,)).fetchone()[0], table


def test_a_deleted_runs_id_answers_404_everywhere_and_is_never_given_again(
    service: Service,
) -> None:
    body = {"object": "gelatin-round", "mode": "custom", "duration_s": 5, "realtime": False}
    first = service.wait_run(service.start_run(**body)["id"])
    assert service.client.get(f"/api/runs/{first['id']}/twin").status_code == 200  # cached
    assert service.client.delete(f"/api/runs/{first['id']}").status_code == 204
    second = service.wait_run(service.start_run(**body)["id"])
    assert second["id"] > first["id"]
    for route in ("", "/twin", "/samples", "/events", "/metrics", "/samples.csv"):
        response = service.client.get(f"/api/runs/{first['id']}{route}")
        assert response.status_code == 404, (route, response.text)
