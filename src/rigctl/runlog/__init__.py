"""Run logs: MCAP writer and schemas, Rerun live view, log reader."""
