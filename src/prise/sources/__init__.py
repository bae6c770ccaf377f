"""Where demonstrations come from: the scripted MetaWorld generator (into the LIBERO HDF5 layout)."""
