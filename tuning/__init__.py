"""Gradient tuners built on berthjax (optax): DP gains (:mod:`berthjax.tuning.dp`), the path
follower (:mod:`berthjax.tuning.pathfollow`) and the VPM (:mod:`berthjax.tuning.vpm`), with JSON
checkpoints (:mod:`berthjax.tuning.checkpoint`).

The folder is the repository's top-level ``tuning/``; it installs as ``berthjax.tuning``
(``pyproject.toml``).  The core of berthjax never imports it; the CLI's ``tune`` command does.
"""
