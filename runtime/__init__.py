"""Build, run and export the generated C (NumPy and a C compiler; no SymPy)."""
