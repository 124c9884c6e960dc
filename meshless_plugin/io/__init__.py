"""I/O: JSON/CSV results, pictures, VTU particle files, SPE10 data."""

from .results import clean_record, write_csv, write_json_atomic

__all__ = ["clean_record", "write_csv", "write_json_atomic"]
