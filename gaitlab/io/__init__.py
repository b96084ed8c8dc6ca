"""Outputs written whole: atomic files and folders, their markers, claims and JSON records."""
