"""Demonstration data: LIBERO-layout HDF5 files, windows, the datamodule and the MetaWorld generator."""
