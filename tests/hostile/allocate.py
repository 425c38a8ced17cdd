"""Allocates memory without bound, touching every page."""

chunks = []
while True:
    chunks.append(b"x" * (32 * 1024 * 1024))
