"""SQLAlchemy Core statements compiled once per dialect and executed through the driver.

The sample writer runs a handful of small statements per batch. Building and cache-keying a
Core expression costs more than SQLite takes to run it (about 50 µs against 10 µs), so the hot
statements are written once with named bind parameters, compiled once per dialect, and then
run with `exec_driver_sql` and a tuple in the compiled order.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import Connection
from sqlalchemy.sql import Executable


class Statement:
    """One Core statement with named bind parameters, run as precompiled driver SQL."""

    def __init__(self, statement: Executable) -> None:
        self.statement = statement
        self._compiled: dict[str, tuple[str, tuple[str, ...], dict[str, Any]]] = {}

    def _for(self, conn: Connection) -> tuple[str, tuple[str, ...], dict[str, Any]]:
        """(SQL, bind names in order, values of the binds the statement fixes itself)."""
        name = conn.dialect.name
        if name not in self._compiled:
            compiled = self.statement.compile(dialect=conn.dialect)  # type: ignore[attr-defined]
            order = tuple(compiled.positiontup or ())
            if not order and compiled.binds:
                raise ValueError(f"dialect {name} does not use positional parameters")
            fixed = {k: b.value for k, b in compiled.binds.items() if b.value is not None}
            self._compiled[name] = (str(compiled), order, fixed)
        return self._compiled[name]

    def run(self, conn: Connection, **params: Any) -> Any:  # driver rows: untyped tuples
        sql, order, fixed = self._for(conn)
        return conn.exec_driver_sql(sql, tuple(params.get(k, fixed.get(k)) for k in order))

    def run_many(self, conn: Connection, rows: Sequence[Mapping[str, Any]]) -> None:
        if rows:
            sql, order, fixed = self._for(conn)
            values = [tuple(row.get(k, fixed.get(k)) for k in order) for row in rows]
            conn.exec_driver_sql(sql, values)
