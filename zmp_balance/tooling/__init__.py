"""Process tooling: node processes with DDS hygiene, and recording (MCAP, step metrics)."""
