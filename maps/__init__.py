"""The shipped harbour maps (TOML + PNG): package data, installed as ``berthjax.shipped.maps``.

Found through :mod:`berthjax.shipped`; ``python experiments/make_maps.py`` redraws them.
"""
