"""Storage: SQLite (WAL) through SQLModel; tables are created only by Alembic migrations."""
