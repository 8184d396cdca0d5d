"""Reading hsmc MCAP recordings back: the offline source, ``hsmc mcap`` and ``hsmc score``."""
