"""The kernel layer: elementary functions, bit helpers and binding, below blocks and engines."""
