"""Study drivers and their TOML configs.

A study is data: a config in ``studies/configs/*.toml`` (validated by
:mod:`constrict.config`) run by the driver module its ``study.kind`` names
in :data:`constrict.config.STUDY_KINDS`, e.g. :mod:`studies.tube_pulling`.
Each driver exposes ``run(cfg, run)`` and ``plot(run_dir, cfg)``.
"""
