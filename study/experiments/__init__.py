"""Experiments: the Monte-Carlo studies, the two experiments of Sec. VII and the robustness sweeps.

Each module turns scene specs (:mod:`study.world`) and estimators (:mod:`study.geometry`) into tables; the thin
scripts in ``scripts/`` write them under ``results/``. Never imports :mod:`study.output` or :mod:`study.cli`.
"""
