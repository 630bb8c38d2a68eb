"""Reproductions of the paper's experiments: Table 2 (functions) and Tables 3-4 (paths)."""
