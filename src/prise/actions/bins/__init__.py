"""Per-dimension uniform bins (RT-2, OpenVLA): one token per action dimension per step."""
