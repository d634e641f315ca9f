"""Master side nodes of the bilateral teleoperator."""
