"""The episode record: MCAP schemas, writer, reader, URDF, Rerun view, index (DESIGN.md §3)."""
