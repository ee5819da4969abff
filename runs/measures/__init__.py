"""Measuring shapes: articular profiles, shape numbers, the paper's findings on them."""
