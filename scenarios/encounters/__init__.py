"""Shipped open-water encounter files: package data, installed as ``berthjax.shipped.scenarios.encounters``."""
