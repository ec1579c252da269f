"""Running episodes: one episode (world × perceiver × agent × observer), and a setting's batch of them."""
