"""Built-in predators."""
