"""Collision-probability methods."""
