"""The delay channel between the master and the slave site."""
