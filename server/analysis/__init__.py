"""`vrobot analyze`: the paper's §V (spectra, highest significant frequency, selection period) from recordings."""
