"""Post-run analysis: report, compare, friction-law identification, plots."""
