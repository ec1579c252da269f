"""The episode record: topic table, schemas, metadata, transforms, CDR and foxglove encodings,
the MCAP writer and reader, the Rerun view, `matcha show` and the index."""
