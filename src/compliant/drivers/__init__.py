"""Device drivers and their loopback fakes: ATI Net F/T (RDT/UDP), WAGO 750 (Modbus TCP)."""
