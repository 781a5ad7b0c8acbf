"""Output: figures, the paper's schematic figures, reproduced values, the claims ledger and the report.

Reads results (tables, values) and scene specs; draws and writes. Never imports :mod:`study.cli`.
"""
