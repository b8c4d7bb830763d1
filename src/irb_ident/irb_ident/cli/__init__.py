"""The commands irb-identify and irb-excite."""
