"""Figures; the only package that imports matplotlib (lazily, Agg backend)."""
