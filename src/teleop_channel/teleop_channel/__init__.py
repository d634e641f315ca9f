"""Delayed channel and recorder of the bilateral teleoperator."""
