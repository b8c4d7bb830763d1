"""The commands: `identify` (irb-identify, through irb_ident.pipeline) and `excite` (irb-excite). No node or library
module imports them."""
