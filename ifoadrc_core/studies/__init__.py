"""Studies, figures and command entry points: the top layer of ``ifoadrc_core``.

The command modules (``accuracy``, ``study``, ``bag``, ``score``; each with ``main(argv) -> int``)
and the paper's studies (``section5``, ``section6``, ``observers_study``) build on every lower
layer; :class:`~ifoadrc_core.studies.registry.Registry` dispatches the ``ifoadrc`` command and
``ifoadrc study``. This is the only layer that imports matplotlib (inside the figure functions,
so a command that writes no figure never imports it). The package itself imports nothing, so
``ifoadrc`` can list its commands without loading the numerics.
"""
