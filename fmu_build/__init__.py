"""shimmy_fmu.fmu_build: turns a model declaration into an FMI 2.0 co-simulation FMU."""
