"""The output-file guard, kept under its old name; the one guard lives in `forestnav.core.inputs`."""

from forestnav.core.inputs import check_out_dir, check_out_file, write_out_file

__all__ = ["check_out_dir", "check_out_file", "write_out_file"]
