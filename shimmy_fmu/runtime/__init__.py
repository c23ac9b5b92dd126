"""shimmy_fmu.runtime."""
