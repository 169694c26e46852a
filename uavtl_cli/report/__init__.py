"""Figures and tables regenerated from finished run folders (``uavtl report``)."""
