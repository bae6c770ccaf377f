"""PRISE: temporal action abstractions via action quantization and BPE (Zheng et al., ICML 2024)."""

__version__ = "0.1.0"
