"""What a stored run is worth: metrics from its blocks and thresholds, the comparison of two runs
and its labels, the difference of two runs' samples."""
