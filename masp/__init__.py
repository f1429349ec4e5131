"""masp: multi-agent autonomous shuttle platform."""

__version__ = "0.1.0"
