"""Controller shells: the FMU (fmpy) and the Zenoh service (eclipse-zenoh)."""
