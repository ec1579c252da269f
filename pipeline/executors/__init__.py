"""Running many independent jobs: in local worker processes or on a Ray cluster."""
