"""Tests of forestnav.perception (a package: its module names repeat those of other test directories)."""
