"""The REST and streaming API of the lab service."""
