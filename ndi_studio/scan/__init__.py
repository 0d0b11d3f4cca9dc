"""Scan in, part mesh out: import (units, hand-eye frame), cleaning (table, fixtures,
clusters) and meshing (ball pivoting, repair)."""
