"""A run's samples: the block codec and layout, the single writer and its journal, the envelope,
reads and windows, the whole-run exports."""
