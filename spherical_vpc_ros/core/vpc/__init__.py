"""Spherical visual predictive control (paper §IV): model, OCP, solver and mode logic."""
