"""CLI commands, one module per area; each defines `register(app)`. Keep top-level imports light."""
