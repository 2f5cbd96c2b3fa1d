"""The three-phase contact model of a bellow on soft contents, its baselines and its fit."""
