"""One class per rig device: wheel encoder, roller, force beam, valve, motor drive, safety."""
