"""mcmc layer."""
