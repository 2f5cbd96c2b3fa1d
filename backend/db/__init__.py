"""The database: engines (SQLite in WAL mode), the tables, CRUD, migrations and the one-server
lock; a run's samples are stored by backend.storage. Tables are created only by Alembic."""
