"""GAMA: generative adversarial MDP alignment on continuous gymnasium domains (Kim et al., ICML 2020)."""
