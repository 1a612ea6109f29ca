"""The standing security suite (issue 13): loopback only, bounded in count and time."""
