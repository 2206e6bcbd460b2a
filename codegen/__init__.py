"""tflm-codegen: design-time package (config, physics, observer design, tuning, C emission, CLI)."""

__version__ = "0.1.0"
