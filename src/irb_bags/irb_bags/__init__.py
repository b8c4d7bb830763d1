"""Bags of robot runs: crash-safe recording, reading, checking, recovery, CSV import, torque-log merging."""
