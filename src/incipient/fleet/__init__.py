"""A fleet of units on dask: a manifest of units, each unit's monitor update a ``dask.distributed`` task
(an embedded LocalCluster by default, an existing cluster by its address), a summary ranked by f̂, and a
simulated fleet to test on.  ``docs/fleet.md`` has the manifest format and the guarantees.

>>> from incipient.fleet import FleetManifest, update_fleet
>>> result = update_fleet(FleetManifest.load("fleet.toml"), "fleet_dir")   # LocalCluster, one worker per core
>>> result.to_dataframe().head()                                           # ranked by f_hat

``import incipient.fleet`` imports neither dask nor the monitor: the names below load on first use.
"""

from .._lazy import lazy_names

_LAZY = {
    "FleetManifest": ".manifest", "UnitEntry": ".manifest", "load_manifest": ".manifest",
    "update_fleet": ".update", "unit_state_path": ".update",
    "FleetResult": ".summary", "read_summary": ".summary", "SUMMARY_COLUMNS": ".summary",
    "UnitOutcome": ".tasks", "UnitTask": ".tasks", "FleetWarning": ".tasks",
    "simulate_fleet": ".simulate", "SimulatedFleet": ".simulate",
    "fleet_client": ".cluster",
    "FleetError": ".errors", "ManifestError": ".errors", "MissingDataError": ".errors", "DataFileError": ".errors",
    "DataOverlapError": ".errors", "UnknownUnitError": ".errors", "NoSummaryError": ".errors",
}

__all__ = sorted(_LAZY)

__getattr__, __dir__ = lazy_names(__name__, _LAZY)
