"""Results as files for people and tools: a gait as text and JSON (``report``), a branch as
CSV or Parquet (``tables``)."""
