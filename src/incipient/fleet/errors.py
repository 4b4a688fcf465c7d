"""The fleet's named errors: every mistake in a manifest, a data file or a fleet directory has its own."""

__all__ = ["FleetError", "ManifestError", "MissingDataError", "DataFileError", "DataOverlapError",
           "UnknownUnitError", "NoSummaryError"]


class FleetError(ValueError):
    """Base class of the fleet's errors (a ValueError, as every bad-input error of incipient)."""


class ManifestError(FleetError):
    """A manifest that cannot be used: unreadable, an unknown key, a missing or repeated unit id, a value of
    the wrong type, a model file that does not exist.  The message names the file, the unit and the key."""


class MissingDataError(FleetError, FileNotFoundError):
    """A unit's data file (or glob pattern) names nothing on disk."""


class DataFileError(FleetError):
    """A unit's data file is not usable as it is (no time column, no rows)."""


class DataOverlapError(FleetError):
    """A data file straddles the last sample the unit has seen: part of it was seen, part is new."""


class UnknownUnitError(FleetError, KeyError):
    """A unit id that the fleet does not have."""

    def __str__(self):  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class NoSummaryError(FleetError, FileNotFoundError):
    """A fleet directory without a summary (no ``incipient fleet update`` has finished there)."""
