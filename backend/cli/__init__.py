"""The `antrum` command and its subcommands (simulate, check, replay, identify, twin, study,
emulator, hil, serve)."""
