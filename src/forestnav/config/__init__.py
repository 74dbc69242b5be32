"""The documents a run is made of: the machine profile (what the machine is) and the mission (what to do).

The simulated world (what the simulator pretends) lives in `forestnav.sim.scenario`; a scenario is
profile + mission + world. Each document is validated on load: an error names the file, the key
path and the closest known key.
"""
