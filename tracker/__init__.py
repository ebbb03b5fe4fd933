"""Middle layer of rotrack: read video, detect the marker pattern, track θ(t)."""
