"""Grasp synthesis (in progress): initial hand placements around an object; the optimiser comes next."""
