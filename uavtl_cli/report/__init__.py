"""Figures and tables regenerated from finished run folders (``uavtl report``)."""

from uavtl_cli.report.build import write_report

__all__ = ["write_report"]
