"""A simulated GarNet database: MuJoCo cloth with real masses, written in the authors' layout."""
