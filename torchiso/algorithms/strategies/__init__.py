"""Evolution strategies: CMA-ES (full and separable covariance, IPOP restarts)."""
