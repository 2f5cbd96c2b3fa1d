"""The run queue: requests stored in the database, run one after the other by the server's
queue thread (no process of its own), with their history; it survives a restart stopped."""
