"""Symbolic derivation of arm dynamics, sliding surfaces, observers and controllers (SymPy; no C)."""
