"""Post-processing: coverage-keeping shortcuts, NLP smoothing, the smoothing pipeline."""
