"""Slave side nodes of the bilateral teleoperator."""
