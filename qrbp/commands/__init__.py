"""The ``qrbp`` subcommands: one module a command, each exposing ``register(parser)``.

A module here parses options, calls the plain functions of ``flight``, ``bench`` and
``groundstation`` that do the work, and prints; the work itself lives in those packages so the
ground station and scripts can call it too.
"""
