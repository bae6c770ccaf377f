"""LeRobotDataset (v3.0 read and written, v2.1 read) to and from our demo files, with pyarrow and
PyAV, the libraries the format is made of (the ``lerobot`` package pins an older torch)."""
