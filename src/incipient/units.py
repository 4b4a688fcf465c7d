"""Time constants used across the package (seconds), so that "a day" is written once."""

__all__ = ["MINUTE_S", "HOUR_S", "DAY_S", "WEEK_S", "YEAR_S"]

MINUTE_S = 60.0
HOUR_S = 3_600.0
DAY_S = 86_400.0
WEEK_S = 7 * DAY_S
#: a year of 365 days (the fault rates "per year" of the coil studies)
YEAR_S = 365.0 * DAY_S
