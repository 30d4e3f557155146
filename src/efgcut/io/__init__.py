"""Input and output: atomic files, ParaView collections, figures, the files of a run."""

from .atomic import write_bytes_atomic, write_csv_atomic, write_json_atomic, write_text_atomic

__all__ = ["write_bytes_atomic", "write_csv_atomic", "write_json_atomic", "write_text_atomic"]
