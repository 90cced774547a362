"""The bus: factory from config, bus-fault detection, DBC loading and frame validation."""
