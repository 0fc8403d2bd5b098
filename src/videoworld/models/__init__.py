"""Neural networks (torch only: no I/O, no Go)."""
