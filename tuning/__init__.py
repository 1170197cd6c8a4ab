"""Gradient tuners built on berthjax (optax). Nothing here yet; the core never imports this package."""
