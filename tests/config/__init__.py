"""Tests of forestnav.config; a package so that test_mission.py does not collide with tests/planning/test_mission.py."""
