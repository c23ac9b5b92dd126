"""shimmy_fmu.report."""
