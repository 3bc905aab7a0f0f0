"""udmc-sumo: Unified Decision-Making and Control (UDMC) on the SUMO traffic simulator."""

__version__ = "0.1.0"
