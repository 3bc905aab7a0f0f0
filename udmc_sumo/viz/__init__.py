"""Figures of a run folder: ``overview`` (map and signals), ``replay`` (bird's-eye animation),
``index`` (an HTML page over a folder of runs). The only package that imports matplotlib, always
with the Agg backend, and only when a figure is made: nothing is imported here."""
