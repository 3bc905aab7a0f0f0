"""Identification of the dynamic bicycle model's parameters (paper eq. 1, Sec. V-B) from a
driving log: ``drive_log`` reads the log, ``fit`` runs SLSQP under physically sound bounds."""
