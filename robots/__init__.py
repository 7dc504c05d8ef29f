"""The shipped robots, each a folder made by ``ftsmc new`` (api/folder.py) like any user's: the
model (derive-all regenerates it: manifest.json, <name>/), its scenario (SPEC §11's rules with the
hand-set values that keep today's experiments comparable, marked as such), the tuning record."""
