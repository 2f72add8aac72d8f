"""Command-line tools over MCAP recordings: info, recover and replay."""
