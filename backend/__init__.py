"""The lab service: run configuration, storage, the run life cycle, the twin, studies, the API and
the `antrum` command, in tiers that import only lower ones (tests/unit/test_layering.py)."""
