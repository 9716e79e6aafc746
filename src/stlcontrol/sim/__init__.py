"""Closed-loop simulation, result objects, metrics and figures."""
