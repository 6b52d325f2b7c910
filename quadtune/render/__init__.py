"""JSON and terminal text for command results."""
