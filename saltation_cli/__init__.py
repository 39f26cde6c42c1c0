"""saltate: particle-resolved DNS of bed-load sediment saltation."""

__version__ = "0.1.0.dev0"
