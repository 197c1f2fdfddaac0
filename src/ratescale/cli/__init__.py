"""Thin command-line interface: each module parses, calls one library function, prints."""
