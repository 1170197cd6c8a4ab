"""Shipped tuned gains files: package data, installed as ``berthjax.shipped.gains``.

``--gains NAME`` (e.g. ``vpm_tuned``) finds them through :mod:`berthjax.shipped`.
"""
