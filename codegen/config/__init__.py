"""Stage 1, config: ``gains.yaml`` read, validated and typed.

:mod:`~.document` (the whole :class:`~.document.Config`, :func:`~.document.load_config`),
one module per section (:mod:`~.plant`, :mod:`~.observer`, :mod:`~.scenario`,
:mod:`~.tuning`, :mod:`~.can`), the motions of the scenario and its set (:mod:`~.motion`),
the strict YAML reader (:mod:`~.yaml_loader`), the schema the dataclasses' fields
declare (:mod:`~.schema`: YAML key, unit, doc, default, range) and the typed accessor
every section parser reads through (:mod:`~.section`).
"""
