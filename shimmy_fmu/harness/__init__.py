"""shimmy_fmu.harness."""
