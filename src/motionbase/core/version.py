"""The package's version, in the bottom layer: every layer names it (provenance, the FMU's description)."""

__version__ = "0.1.0"
