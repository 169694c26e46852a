"""City generation: ITU-R P.1410 buildings (``buildings``) and base-station sites (``sites``)."""
