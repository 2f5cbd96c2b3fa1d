"""Notifications to the lab (Apprise), sent off the rig path."""
