"""Anticipation: staging parts ahead of the person, and the simulation that measures it."""
