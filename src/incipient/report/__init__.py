"""Reports for people: one self-contained HTML page per monitored unit (``incipient report``)."""

from .unit import UnitReport, build_unit_report, render_html, write_unit_report

__all__ = ["UnitReport", "build_unit_report", "render_html", "write_unit_report"]
