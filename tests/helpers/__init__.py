"""Test helpers: synthetic flights, MAVLink peers and relays, the sample log names."""
