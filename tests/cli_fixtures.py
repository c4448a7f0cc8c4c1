"""What the command-line tests share: `gama align` flags for a tiny run (the fixtures on it are in conftest)."""

# `gama align` flags for a run of a few steps on tiny networks: plumbing, not accuracy
TINY_ALIGN = [
    "--map-hidden",
    "16",
    "--dynamics-hidden",
    "16",
    "--discriminator-hidden",
    "16",
    "--policy-hidden",
    "16",
    "--batch-size",
    "32",
    "--model-steps",
    "10",
    "--pretrain-steps",
    "5",
    "--align-steps",
    "10",
    "--inverse-steps",
    "5",
    "--eval-every",
    "5",
    "--eval-size",
    "32",
    "--no-progress",
]
