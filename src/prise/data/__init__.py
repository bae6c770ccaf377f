"""Demonstration data: LIBERO-layout HDF5 files (the only HDF5 code), windows and the datamodule."""
