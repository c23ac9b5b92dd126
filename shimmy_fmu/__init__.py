"""shimmy-fmu: dynamics of shimmying towed wheels (Stépán 1998) — declarations, analysis, FMUs."""

__version__ = "0.1.0"
