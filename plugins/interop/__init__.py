"""Built-in interop."""
