"""The shipped mission scenario files: package data, installed as ``berthjax.shipped.scenarios``.

Found through :mod:`berthjax.shipped` (``berthjax scenarios`` lists them).
"""
