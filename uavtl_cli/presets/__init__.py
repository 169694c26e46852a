"""The shipped learner presets: training-config YAML files, one per name (``paper.yaml``,
``tuned.yaml``), read by ``uavtl_cli.config.presets`` and chosen with ``--learner NAME``
(docs/training.md, "Learner presets"). Package data only: nothing here is imported."""
