"""Test helpers: synthetic flights, MAVLink peers and relays, the shared sample names."""
