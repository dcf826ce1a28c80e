"""Ground-station services of the autopilot daemon (MAVLink microservices)."""
