"""The thesis' Chapter 5 tracking mission as a reusable simulation (pure; the I/O lives in the CLI shells)."""
