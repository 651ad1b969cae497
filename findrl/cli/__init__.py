"""findrl's commands, the top layer: each module is one ``python -m findrl.X`` (and its
``findrl-X`` console script): :mod:`~findrl.cli.train`, :mod:`~findrl.cli.evaluate`,
:mod:`~findrl.cli.interact`, :mod:`~findrl.cli.user_study`, :mod:`~findrl.cli.report`,
:mod:`~findrl.cli.train_simulator`, :mod:`~findrl.cli.train_da_classifier`,
:mod:`~findrl.cli.evaluate_perception`, :mod:`~findrl.cli.calibrate_errors` and
:mod:`~findrl.cli.corpus`; :mod:`~findrl.cli.entry` is what they share (config validation,
clean exits on bad input). ``findrl/<name>.py`` keeps ``python -m findrl.<name>`` working."""
