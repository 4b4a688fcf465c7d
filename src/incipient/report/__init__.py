"""Reports for people: one self-contained HTML page per monitored unit (``incipient report``), and one per
fleet (``incipient fleet report``)."""

from .fleet import FleetReport, build_fleet_report, render_fleet_html, write_fleet_report
from .unit import UnitReport, build_unit_report, render_html, write_unit_report

__all__ = ["UnitReport", "build_unit_report", "render_html", "write_unit_report", "FleetReport",
           "build_fleet_report", "render_fleet_html", "write_fleet_report"]
